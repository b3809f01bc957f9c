//! [`TaskEvent`]: mission phase changes; pickup and dropoff flush latent adaptation.

use crate::message::Header;
use iceoryx2::prelude::ZeroCopySend;

wire_enum! {
    /// What happened.
    pub enum TaskEventKind {
        /// A path starts.
        PathStart = 0,
        /// A path ended.
        PathEnd = 1,
        /// A payload was picked up: the dynamics changed.
        Pickup = 2,
        /// The payload was dropped off: the dynamics changed.
        Dropoff = 3,
        /// An operator asked to restart adaptation.
        ResetAdaptation = 4,
    }
}

wire_struct! {
    /// A mission phase change. Every kind but `PathStart`/`PathEnd` starts a new task epoch.
    #[type_name("latent_flight::TaskEvent::v1")]
    pub message struct TaskEvent {
        /// Common header; `step` is the tick the event takes effect at.
        pub header: Header [""],
        /// Event kind, a `TaskEventKind` (0 path start, 1 path end, 2 pickup, 3 dropoff, 4 reset).
        pub kind: u8 [""],
        /// Reserved, zero.
        pub reserved: [u8; 3] [""],
        /// Task epoch the event starts (or continues, for path events).
        pub task_epoch: u32 [""],
        /// Free-form label (path name, payload name).
        pub label: crate::Text32 [""],
    }
}

impl TaskEvent {
    /// The decoded kind.
    pub fn kind(&self) -> Option<TaskEventKind> {
        TaskEventKind::from_wire(self.kind)
    }
}

impl TaskEventKind {
    /// Whether the event changes the dynamics, so that adaptation must restart.
    pub const fn flushes_adaptation(self) -> bool {
        matches!(
            self,
            TaskEventKind::Pickup | TaskEventKind::Dropoff | TaskEventKind::ResetAdaptation
        )
    }
}
