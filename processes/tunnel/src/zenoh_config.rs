//! The Zenoh session's config: only the endpoints `[tunnel]` names, no scouting.
//!
//! Zenoh's defaults find every peer on the LAN by multicast and gossip and connect to all of
//! them; a tunnel that trusts its peers (iceoryx2-link-tunnel: sample bytes arrive
//! unvalidated) must meet only the host it was told about.

use std::path::Path;

use crate::config::TunnelConfig;

/// The config could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ZenohConfigError {
    /// The `zenoh_config` file could not be read.
    #[error("reading the Zenoh config {path}: {reason}")]
    File {
        /// The file.
        path: String,
        /// What Zenoh said.
        reason: String,
    },
    /// A value was refused by Zenoh.
    #[error("Zenoh refused {key} = {value}: {reason}")]
    Value {
        /// The Zenoh config key.
        key: &'static str,
        /// The value.
        value: String,
        /// What Zenoh said.
        reason: String,
    },
}

/// A JSON list of strings.
fn json_list(items: &[String]) -> String {
    let quoted: Vec<String> = items.iter().map(|s| format!("{s:?}")).collect();
    format!("[{}]", quoted.join(","))
}

/// The session's config for `cfg`, on top of `base` (a file) when given.
pub fn zenoh_config(
    cfg: &TunnelConfig,
    base: Option<&Path>,
) -> Result<zenoh::Config, ZenohConfigError> {
    let mut z = match base {
        Some(path) => zenoh::Config::from_file(path).map_err(|e| ZenohConfigError::File {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?,
        None => zenoh::Config::default(),
    };
    let settings: [(&'static str, String); 9] = [
        ("mode", "\"peer\"".into()),
        ("listen/endpoints", json_list(&cfg.listen)),
        ("connect/endpoints", json_list(&cfg.connect)),
        // Keep trying in the background (every second at most) until the other side answers,
        // and again after it went: open() does not wait (no exit on failure), the tunnel
        // starts either way and says that it waits.
        ("connect/timeout_ms", "-1".into()),
        ("connect/exit_on_failure", "false".into()),
        (
            "connect/retry",
            "{period_init_ms: 250, period_max_ms: 1000, period_increase_factor: 2}".into(),
        ),
        ("scouting/multicast/enabled", "false".into()),
        ("scouting/gossip/enabled", "false".into()),
        // Zenoh's own metrics and admin queries are not for the other side.
        ("adminspace/enabled", "false".into()),
    ];
    for (key, value) in settings {
        z.insert_json5(key, &value)
            .map_err(|e| ZenohConfigError::Value {
                key,
                value: value.clone(),
                reason: e.to_string(),
            })?;
    }
    Ok(z)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn only_the_named_endpoints_and_no_scouting() {
        let cfg = TunnelConfig {
            listen: vec![],
            connect: vec!["tcp/10.0.0.1:7447".into()],
            ..crate::config::example()
        };
        let z = zenoh_config(&cfg, None).unwrap();
        let get = |k: &str| z.get_json(k).unwrap();
        assert_eq!(get("scouting/multicast/enabled"), "false");
        assert_eq!(get("scouting/gossip/enabled"), "false");
        assert!(get("connect/endpoints").contains("tcp/10.0.0.1:7447"));
        // A host that only connects opens no port of its own.
        assert_eq!(get("listen/endpoints").replace(' ', ""), "[]");
    }
}
