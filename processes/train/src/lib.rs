//! The training tools' shared part: reading mcap datasets into episodes ([`dataset`], pairing
//! in [`episodes`]), used by the `train` and `inference_sweep` binaries and by the fuzz target
//! of the reader; copying a log with a label written into it ([`relabel`]).
#![warn(missing_docs)]

pub mod dataset;
pub mod episodes;
