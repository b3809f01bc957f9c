//! [`LogLine`]: one line of a process's text log (its `tracing` output), so the flight log
//! holds what every process said, beside what it sent.

use crate::message::Header;
use iceoryx2::prelude::ZeroCopySend;

wire_enum! {
    /// Severity of a log line; the values are Foxglove's `foxglove.LogLevel`, so the logger
    /// writes them through unchanged.
    pub enum LogLevel {
        /// Debug and trace output.
        Debug = 1,
        /// Progress a user may want to read.
        Info = 2,
        /// Something is wrong but the process carries on.
        Warning = 3,
        /// Something failed.
        Error = 4,
    }
}

wire_struct! {
    /// One log line of one process.
    #[type_name("latent_flight::LogLine::v1")]
    pub message struct LogLine {
        /// Common header; `stamp_ns` is when the line was logged (CLOCK_MONOTONIC).
        pub header: Header [""],
        /// When the line was logged, wall clock (CLOCK_REALTIME), as Foxglove shows it.
        pub realtime_ns: u64 ["ns"],
        /// Line in `file` of the statement that logged it (0: unknown).
        pub line: u32 [""],
        /// Severity, a `LogLevel` (1 debug, 2 info, 3 warning, 4 error).
        pub level: u8 [""],
        /// Reserved, zero.
        pub reserved: [u8; 3] [""],
        /// The process that logged it.
        pub process: crate::Text32 [""],
        /// Source file of the statement (its last 64 bytes).
        pub file: crate::Text64 [""],
        /// The message and its fields (`key=value`), cut at 256 bytes.
        pub message: crate::Text256 [""],
    }
}

impl LogLine {
    /// The decoded severity.
    pub fn log_level(&self) -> Option<LogLevel> {
        LogLevel::from_wire(self.level)
    }
}
