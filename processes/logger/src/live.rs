//! [`LiveView`]: the log's channels served live to the Foxglove app over its WebSocket
//! protocol, by the official `foxglove` crate's server (`[logger] live`, the `live` cargo
//! feature). Every message the writer thread writes into the file goes to the connected apps
//! too, the Foxglove channels (images, annotations, log lines) among them, so the app shows
//! the flight as it happens with the same layout as the file afterwards.
//!
//! Behind a feature because the server brings an async runtime and a WebSocket stack
//! (README: its build cost); without it, a mission that asks for a live view is refused
//! with the command that builds it.

use std::net::SocketAddr;

#[cfg(not(feature = "live"))]
use flight_log::{ChannelId, ChannelInfo};

/// Starting the live view failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LiveError {
    /// This logger was built without the `live` feature.
    #[error(
        "logger.live = \"{0}\" needs the live view, which this logger was built without; \
         build it with `cargo build --release -p logger --features live`"
    )]
    NotBuilt(SocketAddr),
    /// The server did not start (the address is taken, say).
    #[error("serving the live view on {address}: {reason}")]
    Server {
        /// Where it was to listen.
        address: SocketAddr,
        /// What the server reported.
        reason: String,
    },
}

#[cfg(feature = "live")]
mod server {
    use std::collections::HashMap;
    use std::net::SocketAddr;
    use std::sync::Arc;

    use foxglove::{ChannelBuilder, Context, RawChannel, Schema, WebSocketServer};

    use super::LiveError;
    use flight_log::{ChannelId, ChannelInfo};

    /// The running server and one channel per log channel.
    pub struct LiveView {
        // The channels live as long as their context.
        _ctx: Arc<Context>,
        server: foxglove::WebSocketServerHandle,
        channels: HashMap<ChannelId, Arc<RawChannel>>,
        address: SocketAddr,
    }

    impl LiveView {
        /// Serves `channels` on `address` (port 0: any free port; see [`LiveView::address`]).
        pub fn start(address: SocketAddr, channels: &[ChannelInfo]) -> Result<Self, LiveError> {
            let err = |e: &dyn std::fmt::Display| LiveError::Server {
                address,
                reason: e.to_string(),
            };
            // A context of our own: nothing else in the process logs into it.
            let ctx = Context::new();
            let mut live = HashMap::new();
            for c in channels {
                let schema = Schema::new(
                    c.schema_name.clone(),
                    "jsonschema",
                    c.schema.clone().into_bytes(),
                );
                let channel = ChannelBuilder::new(c.topic.clone())
                    .context(&ctx)
                    .message_encoding("json")
                    .schema(schema)
                    .build_raw()
                    .map_err(|e| err(&e))?;
                live.insert(c.id, channel);
            }
            let server = WebSocketServer::new()
                .name("latent-flight logger")
                .context(&ctx)
                .bind(address.ip().to_string(), address.port())
                .start_blocking()
                .map_err(|e| err(&e))?;
            let address = SocketAddr::new(address.ip(), server.port());
            Ok(Self {
                _ctx: ctx,
                server,
                channels: live,
                address,
            })
        }

        /// Where it listens.
        pub fn address(&self) -> SocketAddr {
            self.address
        }

        /// Sends a message the log just wrote on `channel` to every app subscribed to it.
        pub fn log(&self, channel: ChannelId, json: &[u8], log_time_ns: u64) {
            if let Some(c) = self.channels.get(&channel) {
                c.log_with_meta(
                    json,
                    foxglove::PartialMetadata {
                        log_time: Some(log_time_ns),
                    },
                );
            }
        }

        /// Closes the connections and stops the server.
        pub fn stop(self) {
            self.server.stop().wait_blocking();
        }
    }
}

#[cfg(feature = "live")]
pub use server::LiveView;

/// Without the `live` feature there is no live view: this type has no value.
#[cfg(not(feature = "live"))]
pub struct LiveView(std::convert::Infallible);

#[cfg(not(feature = "live"))]
impl LiveView {
    /// Refuses: this logger was built without the feature.
    pub fn start(address: SocketAddr, _channels: &[ChannelInfo]) -> Result<Self, LiveError> {
        Err(LiveError::NotBuilt(address))
    }

    /// Where it listens.
    pub fn address(&self) -> SocketAddr {
        match self.0 {}
    }

    /// Never called: there is no live view.
    pub fn log(&self, _channel: ChannelId, _json: &[u8], _log_time_ns: u64) {
        match self.0 {}
    }

    /// Never called.
    pub fn stop(self) {
        match self.0 {}
    }
}

impl std::fmt::Debug for LiveView {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveView")
            .field("address", &self.address())
            .finish()
    }
}
