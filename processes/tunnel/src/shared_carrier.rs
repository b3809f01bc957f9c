//! [`SharedCarrier`]: the Zenoh carrier, shared between the link (which owns its tunnel) and
//! the loop, so the loop sees the other side's offers move without a look (the link reads
//! the carrier's offer generation only inside a look, and a look holds up the samples).

use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use iceoryx2_bb_elementary::generation::Generation;
use iceoryx2_integrations_zenoh_link_carrier::ZenohCarrier;
use iceoryx2_link_backend::service_description::ServiceDescriptor;
use iceoryx2_link_backend::{Reactive, WakeHandle};
use iceoryx2_link_carrier::{Announcement, Carrier, Offer};

/// The carrier the tunnel runs on: a handle to one [`ZenohCarrier`].
pub struct SharedCarrier(Arc<Mutex<ZenohCarrier>>);

impl SharedCarrier {
    /// Shares `carrier`.
    pub fn new(carrier: ZenohCarrier) -> Self {
        Self(Arc::new(Mutex::new(carrier)))
    }

    /// A watch on the other side's offers.
    pub fn watch(&self) -> OfferWatch {
        OfferWatch {
            carrier: Self(Arc::clone(&self.0)),
            seen: None,
        }
    }

    fn lock(&self) -> MutexGuard<'_, ZenohCarrier> {
        // One thread uses it; a panic there ends the process anyway.
        self.0.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl Carrier for SharedCarrier {
    type AnnouncementError = <ZenohCarrier as Carrier>::AnnouncementError;
    type ListError = <ZenohCarrier as Carrier>::ListError;
    type ChannelError = <ZenohCarrier as Carrier>::ChannelError;
    type Channel = <ZenohCarrier as Carrier>::Channel;

    fn announce(&mut self, announcement: Announcement) -> Result<(), Self::AnnouncementError> {
        self.lock().announce(announcement)
    }

    fn generation(&self) -> Generation {
        self.lock().generation()
    }

    fn offers(&self, callback: &mut dyn FnMut(Offer)) -> Result<(), Self::ListError> {
        self.lock().offers(callback)
    }

    fn open_channel(
        &mut self,
        descriptor: &ServiceDescriptor,
    ) -> Result<Self::Channel, Self::ChannelError> {
        self.lock().open_channel(descriptor)
    }
}

impl Reactive for SharedCarrier {
    fn attach(&mut self, wake: WakeHandle) {
        self.lock().attach(wake);
    }
}

/// Whether the other side's offers changed since the last ask.
pub struct OfferWatch {
    carrier: SharedCarrier,
    seen: Option<Generation>,
}

impl OfferWatch {
    /// Whether the offers moved since the last call (the first call: whether there is a
    /// generation at all). An untracked carrier always counts as moved.
    pub fn moved(&mut self) -> bool {
        let now = self.carrier.generation();
        let moved = !self.seen.is_some_and(|seen| now.unchanged_since(seen));
        self.seen = Some(now);
        moved
    }
}
