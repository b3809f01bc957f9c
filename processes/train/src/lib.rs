//! The training tools' shared part: reading mcap datasets into episodes ([`dataset`]), used
//! by the `train` and `mass_experiment` binaries and by the fuzz target of the reader.
#![warn(missing_docs)]

pub mod dataset;
