//! The logger as a library: its config and loop (`run`), each topic's sink (`sink`), the
//! Foxglove channels drawn from them (`foxglove_view`), the queue into its writer thread
//! (`log_queue`), the live view (`live`, feature `live`), the losses it counts (`loss`), the
//! `dataset` record of a data-collection flight (`dataset_section`);
//! `main.rs` is the thin shell.

pub mod dataset_section;
pub mod foxglove_view;
pub mod live;
pub mod log_queue;
pub mod loss;
pub mod run;
pub mod sink;
