//! [`VelocityCommand`]: the velocity set-point sent to the drone every control tick.

use crate::message::Header;
use iceoryx2::prelude::ZeroCopySend;

wire_enum! {
    /// Who produced a velocity command.
    pub enum CommandSource {
        /// The MPC planner (or another controller) for this tick.
        Planner = 0,
        /// A failsafe (deadline missed, shutdown): hover or land.
        Failsafe = 1,
        /// A human operator (teleop).
        Manual = 2,
        /// The data-collection explorer (smoothed random commands within safety bounds).
        Explorer = 3,
    }
}

wire_struct! {
    /// A velocity command, normalised to −1..1 of the drone's command range
    /// (the Tello link scales it to `rc` units). `header.step` is the tick it is for.
    #[type_name("latent_flight::VelocityCommand::v1")]
    pub message struct VelocityCommand {
        /// Common header; `step` is the control tick this command answers.
        pub header: Header [""],
        /// Right (+) / left velocity; moves the payload's u in the image.
        pub vx: f32 ["1"],
        /// Forward (+, away from the camera) / back velocity; changes the blob area.
        pub vy: f32 ["1"],
        /// Up (+) / down velocity; moves the payload's v in the image.
        pub vz: f32 ["1"],
        /// Yaw rate, clockwise positive.
        pub yaw_rate: f32 ["1"],
        /// Tick of the observation the command was planned from.
        pub obs_step: u64 ["tick"],
        /// Camera frame sequence number of that observation (`NO_FRAME`: none was fresh).
        pub obs_frame_seq: u64 [""],
        /// Time by which the command must reach the drone (same clock as `stamp_ns`).
        pub deadline_ns: u64 ["ns"],
        /// Source, a `CommandSource` (0 planner, 1 failsafe, 2 manual, 3 explorer).
        pub source: u8 [""],
        /// Reserved, zero.
        pub reserved: [u8; 7] [""],
    }
}

/// `obs_frame_seq` of a command planned without a fresh observation.
pub const NO_FRAME: u64 = u64::MAX;

impl VelocityCommand {
    /// The decoded source.
    pub fn source(&self) -> Option<CommandSource> {
        CommandSource::from_wire(self.source)
    }
}
