//! heliwind-foxglove: the live view. It subscribes every data and health topic of the pipeline
//! ([`heliwind_shared::taps::OBSERVED`]) and serves each as a channel of Foxglove's WebSocket
//! protocol (the `foxglove` crate's server), with the contract's JSON Schema and its JSON
//! messages, so that the Foxglove app shows the flight while it runs.
//!
//! It only watches: it acknowledges nothing, so the pipeline never waits for it, and a message
//! is encoded only for a channel some client has subscribed. A client that reads too slowly
//! loses its oldest queued messages (the server's backlog per client), never the pipeline's.

use std::collections::BTreeMap;
use std::sync::Arc;

use foxglove::{ChannelBuilder, PartialMetadata, RawChannel, Schema};
use heliwind_shared::capture::AnyMessage;
use heliwind_shared::taps::OBSERVED;

/// The default port: the one Foxglove's "Open connection" dialog proposes.
pub const DEFAULT_PORT: u16 = 8765;

/// One channel per observed topic, and what went through them.
pub struct LiveView {
    channels: BTreeMap<&'static str, Arc<RawChannel>>,
    forwarded: u64,
}

impl core::fmt::Debug for LiveView {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("LiveView")
            .field("channels", &self.channels.len())
            .field("forwarded", &self.forwarded)
            .finish()
    }
}

impl LiveView {
    /// Declares a channel for every observed topic: its topic name, message encoding `json`,
    /// schema encoding `jsonschema` with the contract's schema name and schema.
    ///
    /// # Errors
    /// A channel the server's context refuses (the error names the topic).
    pub fn open() -> anyhow::Result<Self> {
        let mut channels = BTreeMap::new();
        for spec in OBSERVED {
            let schema = AnyMessage::schema_json(spec.schema)
                .ok_or_else(|| anyhow::anyhow!("{}: no schema {}", spec.name, spec.schema))?;
            let channel = ChannelBuilder::new(spec.name)
                .message_encoding("json")
                .schema(Schema::new(
                    spec.schema,
                    "jsonschema",
                    schema.to_string().into_bytes(),
                ))
                .build_raw()
                .map_err(|e| anyhow::anyhow!("{}: {e}", spec.name))?;
            channels.insert(spec.name, channel);
        }
        Ok(LiveView {
            channels,
            forwarded: 0,
        })
    }

    /// Sends `message` of `topic` to every client subscribed to it, stamped `log_time_ns`
    /// (UTC); nothing when none is. Whether it was sent.
    pub fn forward(&mut self, topic: &str, message: &AnyMessage, log_time_ns: u64) -> bool {
        let Some(channel) = self.channels.get(topic) else {
            return false;
        };
        if !channel.has_sinks() {
            return false;
        }
        let Ok(json) = message.to_json() else {
            return false;
        };
        channel.log_with_meta(
            &json,
            PartialMetadata {
                log_time: Some(log_time_ns),
            },
        );
        self.forwarded += 1;
        true
    }

    /// Messages sent to at least one client so far.
    pub fn forwarded(&self) -> u64 {
        self.forwarded
    }
}

/// The shipped Foxglove layout (wind, sustained wind, turbulence, health), from the project root.
pub const LAYOUT_FILE: &str = "docs/foxglove-layout.json";

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    /// Every panel of the layout is placed, and every message path it plots names an observed
    /// topic and a field of its schema (an array element within the array).
    #[test]
    fn the_shipped_layout_plots_only_fields_that_exist() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(LAYOUT_FILE);
        let layout: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let panels = layout["configById"].as_object().unwrap();
        fn placed(node: &Value, out: &mut Vec<String>) {
            match node {
                Value::String(id) => out.push(id.clone()),
                _ => {
                    placed(&node["first"], out);
                    placed(&node["second"], out);
                }
            }
        }
        let mut ids = Vec::new();
        placed(&layout["layout"], &mut ids);
        let mut configured: Vec<&String> = panels.keys().collect();
        ids.sort_unstable();
        configured.sort_unstable();
        assert_eq!(ids.iter().collect::<Vec<_>>(), configured);

        let field_exists = |path: &str| {
            let (topic, field) = path.split_once('.').unwrap();
            let spec = OBSERVED
                .iter()
                .find(|s| s.name == topic)
                .unwrap_or_else(|| panic!("{path}"));
            let schema = AnyMessage::schema_json(spec.schema).unwrap();
            let (name, index) = match field.strip_suffix(']').and_then(|f| f.split_once('[')) {
                Some((name, i)) => (name, Some(i.parse::<u64>().unwrap())),
                None => (field, None),
            };
            let prop = &schema["properties"][name];
            assert!(prop.is_object(), "{path}: no field {name}");
            if let Some(i) = index {
                assert!(i < prop["maxItems"].as_u64().unwrap(), "{path}");
            }
        };
        let mut plotted = 0;
        for config in panels.values() {
            for p in config["paths"].as_array().into_iter().flatten() {
                field_exists(p["value"].as_str().unwrap());
                plotted += 1;
            }
            if let Some(topic) = config["topicPath"].as_str() {
                assert!(OBSERVED.iter().any(|s| s.name == topic), "{topic}");
            }
        }
        assert!(plotted >= 10, "{plotted}");
    }

    #[test]
    fn every_observed_topic_is_a_channel_and_nothing_is_encoded_without_a_client() {
        let mut view = LiveView::open().unwrap();
        assert_eq!(view.channels.len(), OBSERVED.len());
        let imu = AnyMessage::Imu(Default::default());
        assert!(!view.forward("/sensors/imu", &imu, 1));
        assert!(!view.forward("/not/a/topic", &imu, 1));
        assert_eq!(view.forwarded(), 0);
    }
}
