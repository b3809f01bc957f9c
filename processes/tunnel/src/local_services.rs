//! [`LocalServices`]: which of the crossing topics exist on this host yet. A topic's
//! service appears when a process here first opens it and stays while anyone holds a port,
//! the link's bridge included; so once every crossing topic was seen, nothing new can
//! appear here, and until then asking about the few missing is far cheaper than a look
//! (which reads every service of the host).

use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use shared_types::TopicInfo;

/// The crossing topics not seen on this host yet.
pub struct LocalServices {
    config: Config,
    missing: Vec<(&'static TopicInfo, ServiceName)>,
}

impl LocalServices {
    /// Watches `topics` on the bus `config` is of.
    pub fn new<'a>(
        config: &Config,
        topics: impl IntoIterator<Item = &'a &'static TopicInfo>,
    ) -> anyhow::Result<Self> {
        let missing = topics
            .into_iter()
            .map(|t| {
                ServiceName::new(t.name)
                    .map(|n| (*t, n))
                    .map_err(|e| anyhow::anyhow!("service name {}: {e:?}", t.name))
            })
            .collect::<anyhow::Result<_>>()?;
        Ok(Self {
            config: config.clone(),
            missing,
        })
    }

    /// Whether a topic missing so far exists now (each found is not asked about again). A
    /// topic that cannot be asked about counts as found: a look then finds what is there.
    pub fn appeared(&mut self) -> bool {
        let before = self.missing.len();
        let config = &self.config;
        self.missing.retain(|(topic, name)| {
            match ipc::Service::does_exist(name, config, MessagingPattern::PublishSubscribe) {
                Ok(exists) => !exists,
                Err(e) => {
                    tracing::debug!("asking for {}: {e:?}", topic.name);
                    false
                }
            }
        });
        self.missing.len() < before
    }
}
