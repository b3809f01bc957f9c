//! [`FramePublisher`] and [`FrameSubscriber`]: camera frames over shared memory, written
//! once into the publisher's loaned sample and read in place by the subscriber (zero copy).

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::prelude::*;
use shared_types::topics::{MAX_NODES, MAX_PUBLISHERS, MAX_SUBSCRIBERS};
use shared_types::{FrameHeader, CAMERA_FRAMES, FRAME_BUFFER, MAX_FRAME_BYTES};

use crate::bus::Bus;
use crate::error::{ipc, BusError, ReceiveError, SendError};
use crate::event_loop::{Listener as WakeListener, Wakeable};

type FrameService = iceoryx2::service::port_factory::publish_subscribe::PortFactory<
    ipc::Service,
    [u8],
    FrameHeader,
>;

fn open(
    bus: &Bus,
) -> Result<
    (
        FrameService,
        iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
    ),
    BusError,
> {
    let service_err = |e: Box<dyn std::error::Error + Send + Sync>| BusError::Service {
        topic: CAMERA_FRAMES,
        source: e,
    };
    let name = ServiceName::new(CAMERA_FRAMES).map_err(|e| service_err(ipc(e)))?;
    let data = bus
        .node()
        .service_builder(&name)
        .publish_subscribe::<[u8]>()
        .user_header::<FrameHeader>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(FRAME_BUFFER)
        .history_size(0)
        .max_publishers(MAX_PUBLISHERS)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| service_err(ipc(e)))?;
    let events = crate::ports::event_service(bus.node(), &name, CAMERA_FRAMES)?;
    Ok((data, events))
}

fn port_err(port: &'static str) -> impl Fn(Box<dyn std::error::Error + Send + Sync>) -> BusError {
    move |source| BusError::Port {
        topic: CAMERA_FRAMES,
        port,
        source,
    }
}

/// Publishes frames of at most [`MAX_FRAME_BYTES`].
pub struct FramePublisher {
    _data: FrameService,
    publisher: IoxPublisher<ipc::Service, [u8], FrameHeader>,
    notifier: Notifier<ipc::Service>,
    next_seq: u64,
}

impl std::fmt::Debug for FramePublisher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FramePublisher")
            .field("next_seq", &self.next_seq)
            .finish()
    }
}

impl FramePublisher {
    /// Opens the frame service on `bus`.
    pub fn create(bus: &Bus) -> Result<Self, BusError> {
        let (data, events) = open(bus)?;
        let publisher = data
            .publisher_builder()
            .initial_max_slice_len(MAX_FRAME_BYTES)
            .create()
            .map_err(|e| port_err("frame publisher")(ipc(e)))?;
        let notifier = events
            .notifier_builder()
            .create()
            .map_err(|e| port_err("frame notifier")(ipc(e)))?;
        Ok(Self {
            _data: data,
            publisher,
            notifier,
            next_seq: 0,
        })
    }

    /// Sends `pixels` (at most [`MAX_FRAME_BYTES`]) described by `header` (its `seq` is
    /// stamped here).
    pub fn send(&mut self, mut header: FrameHeader, pixels: &[u8]) -> Result<(), SendError> {
        let loan = |e| SendError::Loan {
            topic: CAMERA_FRAMES,
            source: ipc(e),
        };
        header.header.seq = self.next_seq;
        let mut sample = self
            .publisher
            .loan_slice_uninit(pixels.len())
            .map_err(loan)?;
        *sample.user_header_mut() = header;
        let sample = sample.write_from_slice(pixels);
        sample.send().map_err(|e| SendError::Send {
            topic: CAMERA_FRAMES,
            source: ipc(e),
        })?;
        self.next_seq += 1;
        self.notifier.notify().map_err(|e| SendError::Notify {
            topic: CAMERA_FRAMES,
            source: ipc(e),
        })?;
        Ok(())
    }
}

/// Receives frames and hands their pixels out in place.
pub struct FrameSubscriber {
    _data: FrameService,
    subscriber: IoxSubscriber<ipc::Service, [u8], FrameHeader>,
    listener: WakeListener,
}

impl std::fmt::Debug for FrameSubscriber {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameSubscriber").finish()
    }
}

impl FrameSubscriber {
    /// Opens the frame service on `bus`.
    pub fn create(bus: &Bus) -> Result<Self, BusError> {
        let (data, events) = open(bus)?;
        let subscriber = data
            .subscriber_builder()
            .buffer_size(FRAME_BUFFER)
            .create()
            .map_err(|e| port_err("frame subscriber")(ipc(e)))?;
        let listener = events
            .listener_builder()
            .create()
            .map_err(|e| port_err("frame listener")(ipc(e)))?;
        Ok(Self {
            _data: data,
            subscriber,
            listener,
        })
    }

    /// Calls `f` with the oldest buffered frame, read in shared memory; `false` if none.
    pub fn receive(&self, f: impl FnOnce(&FrameHeader, &[u8])) -> Result<bool, ReceiveError> {
        let sample = self
            .subscriber
            .receive()
            .map_err(|e| ReceiveError::Receive {
                topic: CAMERA_FRAMES,
                source: ipc(e),
            })?;
        match sample {
            Some(s) => {
                f(s.user_header(), s.payload());
                Ok(true)
            }
            None => Ok(false),
        }
    }

    /// Blocks up to `timeout` for a frame's wake-up; `false` on timeout or a signal.
    pub fn wait_wakeup(&self, timeout: std::time::Duration) -> Result<bool, ReceiveError> {
        crate::subscriber::wait_on(&self.listener, timeout, CAMERA_FRAMES)
    }
}

impl Wakeable for FrameSubscriber {
    fn wake_listener(&self) -> &WakeListener {
        &self.listener
    }

    fn consume(&self) {
        let _ = self.listener.try_wait(|_| {});
    }
}
