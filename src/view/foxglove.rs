//! The Foxglove live server (issue #23): the hobs' inputs and the twins' outputs as JSON channels
//! with their JSON Schemas (`schemas/`), and each hob's section as an image, over Foxglove's
//! WebSocket protocol (subprotocol `foxglove.sdk.v1`, crate `foxglove`), so Foxglove's plot,
//! raw-message and image panels show a cook live.
//!
//! A Zenoh client like the page's hub: its callbacks hand each payload to its channel, which
//! queues it for the subscribed Foxglove clients without waiting (a slow client loses the oldest
//! messages, never stalls a twin). A hob's image channel (`…twin/{id}/section/image`, a
//! `foxglove.RawImage` in rgb8, the temperature coloured over the section's own range) is fed
//! from a Zenoh subscription to its `twin/{id}/section` held only while a Foxglove client
//! subscribes to the image, so that the twin draws its section only then.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, Weak};

use foxglove::messages::{RawImage, Timestamp};
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Channel, ChannelBuilder, ChannelId, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use zenoh::pubsub::Subscriber;
use zenoh::Session;

use super::ViewError;
use crate::live::payload::TWIN_OUTPUTS;
use crate::live::LiveError;
use crate::sessions::recording::{now_ns, schema_for};
use crate::twin::section::Section;

/// The section's temperature as an rgb8 image, coloured over its published range.
pub fn section_image(section: &Section, frame_id: &str) -> RawImage {
    let data = section.temperature_rgb8();
    let (sec, nsec) = split_ns(now_ns());
    RawImage {
        timestamp: Some(Timestamp::new(sec, nsec)),
        frame_id: frame_id.to_string(),
        width: section.width_px as u32,
        height: section.height_px as u32,
        encoding: "rgb8".into(),
        step: 3 * section.width_px as u32,
        data: data.into(),
    }
}

fn split_ns(ns: u64) -> (u32, u32) {
    (
        (ns / 1_000_000_000).min(u32::MAX as u64) as u32,
        (ns % 1_000_000_000) as u32,
    )
}

/// A hob's image channel and what feeds it.
struct ImageFeed {
    hob: String,
    channel: Arc<Channel<RawImage>>,
    /// Foxglove clients subscribed, and the Zenoh subscription to the section while any are.
    clients: usize,
    section: Option<Subscriber<()>>,
}

/// What the server's callbacks share.
struct Shared {
    context: Arc<Context>,
    session: Session,
    prefix: String,
    runtime: tokio::runtime::Handle,
    /// The JSON channels by Zenoh key.
    channels: Mutex<HashMap<String, Arc<RawChannel>>>,
    /// The image channels by channel id, and their ids by hob.
    images: Mutex<HashMap<ChannelId, ImageFeed>>,
    image_of_hob: Mutex<HashMap<String, ChannelId>>,
}

impl Shared {
    /// The JSON channel of Zenoh key `key`, made (and advertised) on its first message.
    fn channel(&self, key: &str) -> Option<Arc<RawChannel>> {
        let mut channels = self.channels.lock().expect("foxglove channels lock");
        if let Some(c) = channels.get(key) {
            return Some(c.clone());
        }
        let mut builder = ChannelBuilder::new(key).context(&self.context).message_encoding("json");
        if let Some((name, schema)) = schema_for(key) {
            builder = builder.schema(Schema::new(name, "jsonschema", schema.as_bytes().to_vec()));
        }
        let channel = builder
            .build_raw()
            .map_err(|e| tracing::warn!("foxglove channel {key}: {e}"))
            .ok()?;
        channels.insert(key.to_string(), channel.clone());
        Some(channel)
    }

    /// Advertises hob `id`'s image channel, once.
    fn image_channel(&self, id: &str) {
        let mut by_hob = self.image_of_hob.lock().expect("foxglove images lock");
        if by_hob.contains_key(id) {
            return;
        }
        let topic = format!("{}twin/{id}/section/image", self.prefix);
        let channel: Arc<Channel<RawImage>> = Arc::new(self.context.channel_builder(topic).build());
        by_hob.insert(id.to_string(), channel.id());
        self.images.lock().expect("foxglove images lock").insert(
            channel.id(),
            ImageFeed {
                hob: id.to_string(),
                channel,
                clients: 0,
                section: None,
            },
        );
    }

    /// The hob id of `key` (`{prefix}twin/{id}/…` or `{prefix}hob/{id}/…`).
    fn hob_of<'k>(&self, key: &'k str) -> Option<&'k str> {
        let rest = key.strip_prefix(&self.prefix)?;
        rest.strip_prefix("twin/")
            .or_else(|| rest.strip_prefix("hob/"))?
            .split('/')
            .next()
    }
}

/// Counts each image channel's subscribers; the first makes the server subscribe to the hob's
/// section on Zenoh, the last's going ends it. The callbacks must not block: Zenoh is called
/// from tasks they start.
struct Listener(Weak<Shared>);

impl ServerListener for Listener {
    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        let Some(shared) = self.0.upgrade() else { return };
        let hob = {
            let mut images = shared.images.lock().expect("foxglove images lock");
            let Some(feed) = images.get_mut(&channel.id()) else {
                return;
            };
            feed.clients += 1;
            if feed.clients > 1 {
                return;
            }
            feed.hob.clone()
        };
        let id = channel.id();
        let runtime = shared.runtime.clone();
        runtime.spawn(async move {
            let key = format!("{}twin/{hob}/section", shared.prefix);
            let weak = Arc::downgrade(&shared);
            let subscriber = shared
                .session
                .declare_subscriber(key.clone())
                .callback(move |sample| {
                    let Some(shared) = weak.upgrade() else { return };
                    let Ok(section) = serde_json::from_slice::<Section>(&sample.payload().to_bytes()) else {
                        return;
                    };
                    let channel = shared
                        .images
                        .lock()
                        .expect("foxglove images lock")
                        .get(&id)
                        .map(|f| f.channel.clone());
                    if let Some(channel) = channel {
                        let image = section_image(&section, sample.key_expr().as_str());
                        channel.log_with_meta(
                            &image,
                            PartialMetadata {
                                log_time: Some(now_ns()),
                            },
                        );
                    }
                })
                .await;
            match subscriber {
                Ok(subscriber) => {
                    let mut images = shared.images.lock().expect("foxglove images lock");
                    if let Some(feed) = images.get_mut(&id).filter(|f| f.clients > 0) {
                        feed.section = Some(subscriber);
                    }
                }
                Err(e) => tracing::warn!("foxglove: subscribing to {key}: {e}"),
            }
        });
    }

    fn on_unsubscribe(&self, _client: Client, channel: ChannelView) {
        let Some(shared) = self.0.upgrade() else { return };
        let ended = {
            let mut images = shared.images.lock().expect("foxglove images lock");
            let Some(feed) = images.get_mut(&channel.id()) else {
                return;
            };
            feed.clients = feed.clients.saturating_sub(1);
            if feed.clients > 0 {
                return;
            }
            feed.section.take()
        };
        // Undeclared off the client's loop and outside the lock (undeclaring waits for the
        // subscriber's running callbacks, which take it).
        if let Some(subscriber) = ended {
            shared.runtime.spawn(async move { drop(subscriber) });
        }
    }
}

/// A running Foxglove server; [`FoxgloveServer::stop`] ends it.
pub struct FoxgloveServer {
    /// Where Foxglove connects, e.g. `ws://127.0.0.1:8765`.
    pub url: String,
    handle: foxglove::WebSocketServerHandle,
    shared: Arc<Shared>,
    subscribers: Vec<Subscriber<()>>,
}

/// Starts the Foxglove server of the hobs under `prefix` on `session`, on `addr` (`host:port`;
/// port 0 picks a free one).
pub async fn start(session: &Session, prefix: &str, addr: &str) -> Result<FoxgloveServer, ViewError> {
    let bad = |reason: String| ViewError::Address {
        addr: addr.to_string(),
        reason,
    };
    let (host, port) = addr
        .rsplit_once(':')
        .ok_or_else(|| bad("expected host:port, e.g. 127.0.0.1:8765".into()))?;
    let port: u16 = port.parse().map_err(|e| bad(format!("the port: {e}")))?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    let context = Context::new();
    let shared = Arc::new(Shared {
        context: context.clone(),
        session: session.clone(),
        prefix: prefix.to_string(),
        runtime: tokio::runtime::Handle::current(),
        channels: Mutex::default(),
        images: Mutex::default(),
        image_of_hob: Mutex::default(),
    });
    let handle = WebSocketServer::new()
        .context(&context)
        .name("hobtwin")
        .bind(host, port)
        .listener(Arc::new(Listener(Arc::downgrade(&shared))))
        .start()
        .await
        .map_err(|e| bad(format!("starting the Foxglove server: {e}")))?;
    let mut keys: Vec<String> = TWIN_OUTPUTS.iter().map(|t| format!("{prefix}twin/*/{t}")).collect();
    keys.push(format!("{prefix}hob/*/**"));
    let mut subscribers = Vec::new();
    for key in keys {
        let weak = Arc::downgrade(&shared);
        let subscriber = session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                let Some(shared) = weak.upgrade() else { return };
                let key = sample.key_expr().as_str();
                if let Some(id) = shared.hob_of(key) {
                    shared.image_channel(id);
                }
                if let Some(channel) = shared.channel(key) {
                    channel.log_with_meta(
                        &sample.payload().to_bytes(),
                        PartialMetadata {
                            log_time: Some(now_ns()),
                        },
                    );
                }
            })
            .await
            .map_err(|e| LiveError::zenoh(format!("subscribing to {key}"), e))?;
        subscribers.push(subscriber);
    }
    let shown = if host == "0.0.0.0" || host == "::" {
        "127.0.0.1"
    } else {
        host
    };
    Ok(FoxgloveServer {
        url: format!("ws://{shown}:{}", handle.port()),
        handle,
        shared,
        subscribers,
    })
}

impl FoxgloveServer {
    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.handle.port()
    }

    /// Stops the server and its subscriptions.
    pub async fn stop(self) {
        drop(self.subscribers);
        let feeds: Vec<_> = self
            .shared
            .images
            .lock()
            .expect("foxglove images lock")
            .values_mut()
            .filter_map(|f| f.section.take())
            .collect();
        drop(feeds);
        self.handle.stop().wait().await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_image_is_the_sections_temperature_in_rgb8() {
        let section = Section {
            time_s: 1.0,
            width_px: 3,
            height_px: 1,
            pixel_m: 0.001,
            r_max_m: 0.0015,
            z_top_m: 0.001,
            temperature_c: vec![None, Some(20.0), Some(100.0)],
            water_kg_m3: vec![None; 3],
            temperature_min_c: Some(20.0),
            temperature_max_c: Some(100.0),
            water_min_kg_m3: None,
            water_max_kg_m3: None,
        };
        let image = section_image(&section, "hob/a");
        assert_eq!((image.width, image.height, image.step), (3, 1, 9));
        assert_eq!(image.encoding, "rgb8");
        assert_eq!(&image.data[..], &section.temperature_rgb8()[..]);
    }
}
