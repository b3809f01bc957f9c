//! What every wire message has in common: the [`Header`] and the [`WireMessage`] trait.

use crate::field::{FieldDesc, WireField};
use iceoryx2::prelude::ZeroCopySend;

wire_struct! {
    /// Leads every message: the control tick it belongs to, when it was made, and the
    /// publisher's own message counter (so any subscriber can see loss and reordering).
    #[type_name("latent_flight::Header::v1")]
    pub struct Header {
        /// Control tick k (period 0.25 s) the message belongs to.
        pub step: u64 ["tick"],
        /// Time the message was made: the monotonic wall clock in real time, the simulated
        /// clock in lockstep (so that lockstep logs reproduce bit for bit).
        pub stamp_ns: u64 ["ns"],
        /// Per-publisher message counter from 0, set by the runtime when the message is sent.
        pub seq: u64 [""],
    }
}

/// A fixed-layout message that crosses process boundaries through shared memory.
///
/// Implemented by `wire_struct!` for every message; the trait lets generic code (the runtime's
/// typed ports, the logger) handle all messages from one definition.
pub trait WireMessage:
    iceoryx2::prelude::ZeroCopySend + WireField + Copy + Default + core::fmt::Debug + Send + 'static
{
    /// Versioned type name on the wire.
    const TYPE_NAME: &'static str;
    /// The message's doc comment, used as the schema description.
    const DOC: &'static str;
    /// Every field, in declaration order.
    const FIELDS: &'static [FieldDesc];
    /// The common header.
    fn header(&self) -> &Header;
    /// The common header, mutable.
    fn header_mut(&mut self) -> &mut Header;

    /// The message as one JSON object.
    fn to_json(&self) -> String {
        let mut out = String::with_capacity(256);
        self.write_json(&mut out);
        out
    }

    /// Reads a message back from its JSON rendering.
    fn from_json(json: &[u8]) -> Result<Self, String> {
        let v: serde_json::Value =
            serde_json::from_slice(json).map_err(|e| format!("{}: {e}", Self::TYPE_NAME))?;
        let mut msg = Self::default();
        msg.read_json(&v)
            .map_err(|e| format!("{}: {e}", Self::TYPE_NAME))?;
        Ok(msg)
    }

    /// The JSON Schema of the message, generated from its field table.
    fn json_schema() -> String {
        let mut out = String::with_capacity(2048);
        crate::field::write_json_schema(Self::TYPE_NAME, Self::DOC, Self::FIELDS, &mut out);
        out
    }
}
