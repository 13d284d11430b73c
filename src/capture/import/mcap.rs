//! A ROS 2 bag in MCAP form: image topics (`sensor_msgs/msg/Image`,
//! `CompressedImage`) mapped to rig cameras, and `JointState` topics.
//!
//! Stamps are the messages' header stamps; a topic whose header stamps are
//! all zero gets the bag's log time instead (counted in the notes). A topic
//! with some zero stamps among real ones does not mix the two clocks: its
//! unstamped messages are left out (images dropped, joint states named in a
//! note).
//! The bag is memory-mapped, not read into memory: the operating system
//! pages it in as the messages are read, so a bag larger than the memory
//! imports (images go to the staging folder as they come).

use std::collections::BTreeMap;
use std::path::Path;

use super::frames::StagedImage;
use super::joints::{self, JointMessage};
use super::ros_msgs::{
    COMPRESSED_IMAGE, CompressedImageMsg, IMAGE, ImageMsg, JOINT_STATE, JointStateMsg, PixelError,
    Pixels,
};
use super::staging::Staging;
use super::{Dropped, ImportError, ImportOptions, ImportReport, Recording, TopicMap};
use crate::rig::Rig;

/// What a mapped topic is for.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Role {
    /// Images of this rig camera.
    Camera(usize),
    /// Joint states.
    Joints,
}

/// Imports `bag` into a new capture set at `out` (see the module docs of
/// [`super`]); `progress(messages read, messages in the bag or 0)`.
pub fn import_mcap(
    bag: &Path,
    map: &TopicMap,
    rig: &Rig,
    out: &Path,
    opts: &ImportOptions,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<ImportReport, ImportError> {
    let roles = roles(map, rig)?;
    let bytes = map_bag(bag)?;
    let bytes: &[u8] = &bytes;
    let bag_err = |e: ::mcap::McapError| ImportError::Bag {
        path: bag.to_path_buf(),
        message: e.to_string(),
    };
    let summary = ::mcap::Summary::read(bytes).map_err(bag_err)?;
    let mut topics: BTreeMap<String, String> = BTreeMap::new();
    if let Some(s) = &summary {
        for c in s.channels.values() {
            topics.insert(c.topic.clone(), type_of(c));
        }
        check_topics(&roles, &topics, &BTreeMap::new())?;
    }
    let total = summary
        .as_ref()
        .and_then(|s| s.stats.as_ref())
        .map_or(0, |s| s.message_count);
    let mut reader = Reader::new(rig, Staging::new(out)?);
    let mut done = 0u64;
    for m in ::mcap::MessageStream::new(bytes).map_err(bag_err)? {
        let m = m.map_err(bag_err)?;
        let topic = &m.channel.topic;
        topics
            .entry(topic.clone())
            .or_insert_with(|| type_of(&m.channel));
        if let Some(&role) = roles.get(topic) {
            let compressed = check_type(topic, role, &m.channel)?;
            reader.message(topic, role, compressed, &m.data, m.log_time as f64 * 1e-9)?;
        }
        done += 1;
        if done.is_multiple_of(64) {
            progress(done, total);
        }
    }
    progress(done, total);
    check_topics(&roles, &topics, &reader.counts)?;
    let rec = reader.into_recording(map, rig, opts)?;
    super::finish(rig, rec, opts)
}

/// The bag's bytes, memory-mapped (as the `mcap` crate's own readers do).
fn map_bag(bag: &Path) -> Result<memmap2::Mmap, ImportError> {
    let io = |source| ImportError::Io {
        path: bag.to_path_buf(),
        source,
    };
    let file = std::fs::File::open(bag).map_err(io)?;
    // SAFETY: the map is only read. Another process truncating or writing
    // the bag while it is imported is undefined behaviour of any mapped
    // reader; a bag being recorded is not a bag to import.
    unsafe { memmap2::Mmap::map(&file) }.map_err(io)
}

/// `sensor_msgs/msg/Image (cdr)`.
fn type_of(c: &::mcap::Channel) -> String {
    let schema = c.schema.as_ref().map_or("no schema", |s| s.name.as_str());
    format!("{schema} ({})", c.message_encoding)
}

/// Each mapped topic's role, the cameras checked against the rig.
fn roles(map: &TopicMap, rig: &Rig) -> Result<BTreeMap<String, Role>, ImportError> {
    let mut roles = BTreeMap::new();
    if map.cameras.is_empty() || map.joints.is_empty() {
        return Err(ImportError::Invalid {
            path: "topic map".into(),
            message: "give at least one image topic and one joint-state topic".into(),
        });
    }
    let mut topic_of: BTreeMap<usize, &str> = BTreeMap::new();
    for (topic, cam) in &map.cameras {
        let c = super::rig_camera(rig, topic, cam)?;
        // Two topics on one camera would interleave as one camera's images.
        if let Some(other) = topic_of.insert(c, topic) {
            return Err(ImportError::Invalid {
                path: "topic map".into(),
                message: format!(
                    "topics `{other}` and `{topic}` are both mapped to camera `{cam}`: map each camera from one topic"
                ),
            });
        }
        roles.insert(topic.clone(), Role::Camera(c));
    }
    for t in &map.joints {
        if roles.insert(t.clone(), Role::Joints).is_some() {
            return Err(ImportError::Invalid {
                path: "topic map".into(),
                message: format!("topic `{t}` is mapped twice"),
            });
        }
    }
    Ok(roles)
}

/// Every mapped topic is in the bag (and, once read, has messages).
fn check_topics(
    roles: &BTreeMap<String, Role>,
    topics: &BTreeMap<String, String>,
    counts: &BTreeMap<String, usize>,
) -> Result<(), ImportError> {
    let read = !counts.is_empty() || roles.keys().all(|t| !topics.contains_key(t));
    for topic in roles.keys() {
        let missing = !topics.contains_key(topic) || (read && !counts.contains_key(topic));
        if missing {
            let available = topics
                .iter()
                .map(|(t, ty)| format!("{t} [{ty}]"))
                .collect::<Vec<_>>()
                .join(", ");
            return Err(ImportError::MissingTopic {
                topic: topic.clone(),
                available: if available.is_empty() {
                    "none".into()
                } else {
                    available
                },
            });
        }
    }
    Ok(())
}

/// The channel's type fits the topic's role; `true` for a
/// `CompressedImage` topic.
fn check_type(topic: &str, role: Role, c: &::mcap::Channel) -> Result<bool, ImportError> {
    let schema = c.schema.as_ref().map_or("", |s| s.name.as_str());
    let ok = match role {
        Role::Camera(_) => schema == IMAGE || schema == COMPRESSED_IMAGE,
        Role::Joints => schema == JOINT_STATE,
    };
    if !ok || c.message_encoding != "cdr" {
        return Err(ImportError::WrongType {
            topic: topic.into(),
            found: type_of(c),
            expected: match role {
                Role::Camera(_) => format!("{IMAGE} or {COMPRESSED_IMAGE} (cdr)"),
                Role::Joints => format!("{JOINT_STATE} (cdr)"),
            },
        });
    }
    Ok(schema == COMPRESSED_IMAGE)
}

/// The state of one pass over the bag.
struct Reader<'r> {
    rig: &'r Rig,
    staging: Staging,
    images: Vec<StagedImage>,
    bayer: Vec<Option<Option<crate::capture::bayer::BayerPattern>>>,
    joints: Vec<JointMessage>,
    dropped: Vec<Dropped>,
    /// Messages read per mapped topic.
    counts: BTreeMap<String, usize>,
    /// Per topic, the indices of the messages with a zero header stamp.
    log_stamped: BTreeMap<String, Vec<usize>>,
    /// Messages per topic with a header stamp.
    header_stamped: BTreeMap<String, usize>,
    /// Topic and message index of each of `images`.
    image_origin: Vec<(String, usize)>,
}

impl<'r> Reader<'r> {
    fn new(rig: &'r Rig, staging: Staging) -> Self {
        Self {
            rig,
            staging,
            images: Vec::new(),
            bayer: vec![None; rig.cameras.len()],
            joints: Vec::new(),
            dropped: Vec::new(),
            counts: BTreeMap::new(),
            log_stamped: BTreeMap::new(),
            header_stamped: BTreeMap::new(),
            image_origin: Vec::new(),
        }
    }

    /// The header stamp, else the log time (each counted).
    fn stamp(&mut self, topic: &str, index: usize, header: Option<f64>, log_s: f64) -> f64 {
        match header {
            Some(t) => {
                *self.header_stamped.entry(topic.into()).or_default() += 1;
                t
            }
            None => {
                self.log_stamped
                    .entry(topic.into())
                    .or_default()
                    .push(index);
                log_s
            }
        }
    }

    fn message(
        &mut self,
        topic: &str,
        role: Role,
        compressed: bool,
        data: &[u8],
        log_s: f64,
    ) -> Result<(), ImportError> {
        let count = self.counts.entry(topic.into()).or_default();
        let index = *count;
        *count += 1;
        match role {
            Role::Joints => {
                let m = JointStateMsg::decode(data).map_err(|e| ImportError::Message {
                    origin: topic.into(),
                    index,
                    field: e.field.clone(),
                    message: e.message.clone(),
                })?;
                let time_s = self.stamp(topic, index, m.stamp_s, log_s);
                self.joints.push(JointMessage {
                    source: format!("topic `{topic}`"),
                    index,
                    time_s,
                    names: m.name,
                    positions: m.position,
                });
                Ok(())
            }
            Role::Camera(c) => self.image(topic, index, c, compressed, data, log_s),
        }
    }

    /// One image message: staged, or dropped with its reason (a damaged
    /// message), or a fatal error (an encoding tagan does not read).
    fn image(
        &mut self,
        topic: &str,
        index: usize,
        c: usize,
        compressed: bool,
        data: &[u8],
        log_s: f64,
    ) -> Result<(), ImportError> {
        let decoded: Result<(Option<f64>, Result<Pixels, PixelError>), _> = if compressed {
            CompressedImageMsg::decode(data).map(|m| (m.stamp_s, m.pixels()))
        } else {
            ImageMsg::decode(data).map(|m| (m.stamp_s, m.pixels()))
        };
        let drop = |reader: &mut Self, time_s: f64, why: String| {
            reader.dropped.push(Dropped {
                time_s,
                cameras: vec![reader.rig.cameras[c].name.clone()],
                reason: format!("topic `{topic}` message {index}: {why}"),
            });
        };
        let (stamp, pixels) = match decoded {
            Ok(d) => d,
            Err(e) => {
                drop(self, log_s, format!("does not decode: {e}"));
                return Ok(());
            }
        };
        let time_s = self.stamp(topic, index, stamp, log_s);
        let pixels = match pixels {
            Ok(p) => p,
            Err(PixelError::Unsupported(message)) => {
                return Err(ImportError::Encoding {
                    topic: topic.into(),
                    index,
                    message,
                });
            }
            Err(PixelError::Corrupt(why)) => {
                drop(self, time_s, why);
                return Ok(());
            }
        };
        match self.staging.put(&self.rig.cameras[c], pixels) {
            Ok((file, bayer)) => {
                super::note_bayer(&mut self.bayer, self.rig, c, bayer)?;
                self.images.push(StagedImage {
                    camera: c,
                    time_s,
                    file,
                });
                self.image_origin.push((topic.into(), index));
            }
            Err(Ok(why)) => drop(self, time_s, why),
            Err(Err(e)) => return Err(e),
        }
        Ok(())
    }

    fn into_recording(
        mut self,
        map: &TopicMap,
        rig: &Rig,
        opts: &ImportOptions,
    ) -> Result<Recording, ImportError> {
        let images_read = self
            .counts
            .iter()
            .filter(|(t, _)| map.cameras.contains_key(*t))
            .map(|(_, n)| n)
            .sum();
        let clock_notes = self.one_clock_per_topic()?;
        let (trajectory, mut notes) =
            joints::merge(&self.joints, rig.arm.joint_names(), opts.max_gap_ms * 1e-3)?;
        notes.splice(0..0, clock_notes);
        Ok(Recording {
            staging: self.staging,
            images: self.images,
            bayer: self.bayer,
            images_read,
            dropped: self.dropped,
            notes,
            trajectory,
        })
    }

    /// A topic all unstamped is on the bag's log time (a note says so); on
    /// a topic with header stamps, its unstamped messages are left out
    /// rather than put on a second clock: images dropped (one entry each),
    /// joint states named in a note.
    fn one_clock_per_topic(&mut self) -> Result<Vec<String>, ImportError> {
        let mut notes = Vec::new();
        for (topic, unstamped) in std::mem::take(&mut self.log_stamped) {
            let n = self.counts.get(&topic).copied().unwrap_or(0);
            if !self.header_stamped.contains_key(&topic) {
                notes.push(format!(
                    "topic `{topic}`: {} of {n} messages have a zero header stamp: stamped with the bag's log time",
                    unstamped.len()
                ));
                continue;
            }
            let source = format!("topic `{topic}`");
            self.joints
                .retain(|m| m.source != source || unstamped.binary_search(&m.index).is_err());
            self.drop_unstamped_images(&topic, &unstamped)?;
            notes.push(format!(
                "topic `{topic}`: {} of {n} messages have a zero header stamp among stamped ones (message {}): left out, not put on the bag's log time (another clock)",
                unstamped.len(),
                first_few(&unstamped)
            ));
        }
        Ok(notes)
    }

    /// Drops the staged images of `topic` at the message indices `which`.
    fn drop_unstamped_images(&mut self, topic: &str, which: &[usize]) -> Result<(), ImportError> {
        let mut k = 0;
        while k < self.images.len() {
            let (t, index) = &self.image_origin[k];
            if t != topic || which.binary_search(index).is_err() {
                k += 1;
                continue;
            }
            let img = self.images.remove(k);
            let (_, index) = self.image_origin.remove(k);
            self.staging.remove(&img.file)?;
            self.dropped.push(Dropped {
                time_s: img.time_s,
                cameras: vec![self.rig.cameras[img.camera].name.clone()],
                reason: format!(
                    "topic `{topic}` message {index}: a zero header stamp among stamped messages (the bag's log time is another clock)"
                ),
            });
        }
        Ok(())
    }
}

/// Up to three indices and how many more: `0, 4, 9 and 2 more`.
fn first_few(indices: &[usize]) -> String {
    let shown: Vec<String> = indices.iter().take(3).map(usize::to_string).collect();
    match indices.len().saturating_sub(3) {
        0 => shown.join(", "),
        more => format!("{} and {more} more", shown.join(", ")),
    }
}
