//! The iceoryx2 wiring every latent-flight process uses; processes stay thin glue.
//!
//! - [`Bus`]: a node under a per-run service-name prefix (tests use a unique one each), the
//!   factory of typed ports, dead-node detection and stale-resource cleanup.
//! - [`Publisher`] / [`Subscriber`]: each topic of [`shared_types::topics`] is a
//!   publish-subscribe service paired with an event service; a send notifies, a wake drains
//!   completely (events coalesce). Per-publisher sequence numbers count loss and reordering.
//! - [`EventLoop`]: a WaitSet over inputs with deadlines and an interval; missed deadlines and
//!   loop-body times go into [`LoopStats`], which [`HealthReporter`] publishes.
//! - [`lockstep::await_step`]: advance when tick k's message arrives (deterministic runs).
//! - [`Node`]: a process's logic as a node (ports declared, one tick, no I/O); [`drive`]
//!   runs any node on the bus in real time or lockstep, [`replay::replay`] over a recorded
//!   flight.
//! - [`Shutdown`]: SIGINT and SIGTERM through `ctrlc`, iceoryx2's own handling disabled.
//! - [`config`]: mission TOML files into typed structs, unknown keys rejected, errors naming
//!   the file and the key.
#![warn(missing_docs)]

mod blind_watch;
mod bus;
mod cli;
pub mod clock;
pub mod clock_follow;
mod command_watchdog;
pub mod config;
pub mod drive;
pub mod error;
pub mod event_loop;
mod frames;
mod health;
pub mod link;
mod live_ports;
pub mod lockstep;
pub mod log_forward;
mod logging;
mod loop_stats;
pub mod node;
mod node_ports;
mod ports;
mod priority;
mod publisher;
pub mod replay;
pub mod send_ledger;
mod sequence;
mod shutdown;
mod side_thread;
mod subscriber;
mod tick_clock;

pub use blind_watch::BlindWatch;
pub use bus::{close_domain, Bus, BusConfig, DeadNode, DomainClose};
pub use cli::{process_main, ProcessArgs, ProcessContext, StartError};
pub use clock::{host_monotonic_ns, monotonic_ns, realtime_ns};
pub use command_watchdog::{CommandWatchdog, Rejected};
pub use drive::{drive, DriveError};
pub use error::{BusError, LoopError, ReceiveError, SendError, ShutdownError};
pub use event_loop::{EventLoop, Exit, Flow, Input, Wake};
pub use frames::{FramePublisher, FrameSubscriber};
pub use health::{HealthReporter, HEALTH_PERIOD_NS};
pub use logging::init_logging;
pub use loop_stats::{LoopStats, TimingSummary};
pub use node::{Node, NodeStatus, Ports, PortsError, Realtime, Tick, TickError, TickFailed};
pub use node_ports::{InputPort, Lockstep, OutputPort, DEFAULT_INPUT_BUFFER};
pub use priority::lower_priority;
pub use publisher::{linger, Publisher, LINGER};
pub use sequence::{SequenceCheck, SequenceTracker};
pub use shutdown::Shutdown;
pub use subscriber::{Subscriber, SubscriberStats};
pub use tick_clock::{is_future_stamp, is_future_tick, TickClock, MAX_TICKS_AHEAD};
