//! [`Health`]: each process's periodic self-report.

use crate::message::Header;
use iceoryx2::prelude::ZeroCopySend;

wire_enum! {
    /// Life-cycle state of a process.
    pub enum ProcessState {
        /// Setting up ports, loading models.
        Starting = 0,
        /// Working normally.
        Running = 1,
        /// Working, but inputs are late or missing, or a failsafe is active.
        Degraded = 2,
        /// Shutting down.
        Stopping = 3,
    }
}

wire_struct! {
    /// Loop timing and fault counters of one process, published about once a second.
    #[type_name("latent_flight::Health::v1")]
    pub message struct Health {
        /// Common header.
        pub header: Header [""],
        /// Process name.
        pub process: crate::Text32 [""],
        /// Operating-system process id.
        pub pid: u32 [""],
        /// Process state, a `ProcessState` (0 starting, 1 running, 2 degraded, 3 stopping).
        pub state: u8 [""],
        /// Reserved, zero.
        pub reserved: [u8; 3] [""],
        /// Median loop-body time over the last report window.
        pub loop_p50_us: f32 ["us"],
        /// 99th percentile loop-body time over the last report window.
        pub loop_p99_us: f32 ["us"],
        /// Longest loop-body time over the last report window.
        pub loop_max_us: f32 ["us"],
        /// Reserved, zero.
        pub reserved2: [u8; 4] [""],
        /// Missed deadlines since start.
        pub missed_deadlines: u64 [""],
        /// Messages lost or dropped since start.
        pub dropped_messages: u64 [""],
        /// Loop iterations since start.
        pub loop_count: u64 [""],
    }
}

impl Health {
    /// The decoded state.
    pub fn process_state(&self) -> Option<ProcessState> {
        ProcessState::from_wire(self.state)
    }
}
