//! rosbag2 bags in MCAP: a writer and a reader.
//!
//! The file is one MCAP file (the MCAP format specification, <https://mcap.dev/spec>) in the
//! `ros2` profile, as `rosbag2_storage_mcap` writes it:
//! - the header's profile is `ros2`;
//! - one schema per message type: name `package/msg/Name`, encoding `ros2msg`, data the full
//!   `.msg` definition with its dependencies ([`RosMessage::definition`]);
//! - one channel per topic: message encoding `cdr`, metadata `offered_qos_profiles` (a YAML list
//!   of QoS profiles, [`Qos::yaml`]);
//! - messages: the CDR payload with its encapsulation header, log time = publish time in
//!   nanoseconds, a per-channel sequence number;
//! - chunked (1 MiB), uncompressed, with message indexes, chunk indexes, statistics and the
//!   summary-offset section, so readers seek instead of scanning. (The `mcap` crate's zstd and
//!   lz4 are C bindings; compress afterwards with `mcap compress` if size matters.)
//!
//! **A bare `.mcap` file, no rosbag2 directory.** Every reader tandem targets opens the file
//! itself: the `rosbags` Python library (`rosbags.rosbag2.Reader("x.mcap")` dispatches on the
//! `.mcap` suffix to its MCAP reader, which needs only the summary and channel metadata);
//! Foxglove; and `ros2 bag play x.mcap` / `ros2 bag info x.mcap` (rosbag2 reads a single storage
//! file without `metadata.yaml` by asking the storage plug-in for the metadata; Iron and later
//! pick the plug-in by the extension, Humble wants `-s mcap`). So no `metadata.yaml` is written
//! and no directory is made.
//!
//! **QoS with integer policies.** For a bare MCAP file rosbag2's plug-in reports metadata version
//! 2, so rosbag2 parses `offered_qos_profiles` in its pre-version-9 form, where the policies are
//! the `rmw_qos_*_policy_t` enum values as integers (version 9, Jazzy's `metadata.yaml`, writes
//! them as strings; rosbags reads both).
//!
//! **Finishing.** [`BagWriter::finish`] writes the data end, the summary and the footer. Dropping
//! the writer finishes it too (the `mcap` writer's `Drop`), so an early return or a panic that
//! unwinds still leaves a complete, indexed file. A process killed outright (SIGKILL, or SIGINT
//! without a handler) leaves no summary, but the chunks are written to the file as they fill
//! (uncompressed, through a 64 KiB buffer), so it loses only what was not yet flushed:
//! [`BagReader`] reads such a file by scanning it, up to the last whole record
//! ([`BagReader::damage`] says where it stopped), and `mcap recover` rebuilds its index.
//! [`BagWriter::flush`] closes the open chunk and flushes the buffer.
//!
//! [`BagReader`] never panics on a damaged file: truncation, flipped bytes, wrong lengths all come
//! back as a [`BagError`] that names the file and what is wrong, or, where a file without summary
//! is scanned, as its [`BagReader::damage`] (checked by mutation tests: every truncation of a bag
//! and random corruptions).

use crate::config::check_topic_name;
use crate::msg::{self, MsgError, RosMessage};
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The `library` string in the MCAP header.
pub const LIBRARY: &str = concat!("tandem-ros/", env!("CARGO_PKG_VERSION"), " ", "(mcap-rust)");

/// The largest bag [`BagReader::open`] reads (it reads the whole file into memory), 1 GiB.
pub const DEFAULT_MAX_BAG_BYTES: u64 = 1 << 30;

/// Errors writing or reading a bag; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// The output exists and overwriting was not asked for.
    #[error("{path}: already exists; pass --force to overwrite it")]
    Exists {
        /// The file.
        path: String,
    },
    /// Opening, reading or writing the file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        source: std::io::Error,
    },
    /// The MCAP layer refused a record or found the file malformed.
    #[error("{path}: {what}")]
    Mcap {
        /// The file.
        path: String,
        /// What is wrong (with the MCAP library's words).
        what: String,
    },
    /// A topic name that ROS 2 would refuse.
    #[error("{path}: {message}")]
    TopicName {
        /// The file.
        path: String,
        /// What is expected.
        message: String,
    },
    /// A topic written (or asked for) with a type other than the one it has.
    #[error("{path}: topic {topic} carries {recorded}, not {requested}")]
    TopicType {
        /// The file.
        path: String,
        /// The topic.
        topic: String,
        /// Its type in the bag.
        recorded: String,
        /// The type asked for.
        requested: String,
    },
    /// A topic the bag does not have.
    #[error("{path}: no topic {topic} (the bag has {known})")]
    NoTopic {
        /// The file.
        path: String,
        /// The topic asked for.
        topic: String,
        /// The topics it has, comma-separated.
        known: String,
    },
    /// A message whose payload does not decode as its topic's type.
    #[error("{path}: topic {topic}, message {index} (log time {log_time_ns} ns): {source}")]
    Decode {
        /// The file.
        path: String,
        /// The topic.
        topic: String,
        /// Index of the message within the topic, from 0.
        index: u64,
        /// Its log time.
        log_time_ns: u64,
        /// What the CDR decoder said.
        source: MsgError,
    },
    /// The file is larger than the reader's limit.
    #[error("{path}: {size} bytes, larger than the limit of {limit} bytes")]
    TooLarge {
        /// The file.
        path: String,
        /// Its size (at least).
        size: u64,
        /// The limit.
        limit: u64,
    },
    /// A write after [`BagWriter::finish`].
    #[error("{path}: the bag is already finished")]
    Finished {
        /// The file.
        path: String,
    },
}

fn mcap_err(path: &Path, e: impl std::fmt::Display) -> BagError {
    BagError::Mcap {
        path: path.display().to_string(),
        what: e.to_string(),
    }
}

/// The QoS a topic's publisher offered, recorded in the channel's `offered_qos_profiles` so that
/// `ros2 bag play` offers the same (ROS 2 QoS policies: history, depth, reliability, durability).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Qos {
    /// Reliable (else best effort).
    pub reliable: bool,
    /// Transient local (latched; else volatile).
    pub transient_local: bool,
    /// History depth (keep last).
    pub depth: u32,
}

impl Qos {
    /// rclcpp's default for publishers: reliable, volatile, keep last 10.
    pub const RELIABLE: Qos = Qos {
        reliable: true,
        transient_local: false,
        depth: 10,
    };
    /// `rmw_qos_profile_sensor_data`: best effort, volatile, keep last 5.
    pub const SENSOR_DATA: Qos = Qos {
        reliable: false,
        transient_local: false,
        depth: 5,
    };
    /// tf2's `/tf` broadcaster: reliable, volatile, keep last 100.
    pub const TF: Qos = Qos {
        reliable: true,
        transient_local: false,
        depth: 100,
    };

    /// The `offered_qos_profiles` string: a YAML list of one profile with the integer values of
    /// `rmw_qos_history_policy_t` (1 keep last), `rmw_qos_reliability_policy_t` (1 reliable,
    /// 2 best effort), `rmw_qos_durability_policy_t` (1 transient local, 2 volatile) and
    /// `rmw_qos_liveliness_policy_t` (1 automatic), durations 0 (`RMW_DURATION_UNSPECIFIED`: the
    /// default, infinite), in the layout yaml-cpp gives rosbag2's encoder.
    pub fn yaml(&self) -> String {
        let zero = "\n    sec: 0\n    nsec: 0";
        format!(
            "- history: 1\n  depth: {}\n  reliability: {}\n  durability: {}\n  deadline:{zero}\n  \
             lifespan:{zero}\n  liveliness: 1\n  liveliness_lease_duration:{zero}\n  \
             avoid_ros_namespace_conventions: false",
            self.depth,
            if self.reliable { 1 } else { 2 },
            if self.transient_local { 1 } else { 2 },
        )
    }
}

struct Channel {
    id: u16,
    ty: &'static str,
    sequence: u32,
}

/// What a finished bag holds.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BagSummary {
    /// Messages written.
    pub message_count: u64,
    /// Per topic: (name, type, messages), sorted by name.
    pub topics: Vec<(String, String, u64)>,
    /// Earliest and latest log time, ns (`None` without messages).
    pub span_ns: Option<(u64, u64)>,
}

/// Writes a rosbag2 MCAP file (see the module doc).
pub struct BagWriter {
    path: PathBuf,
    inner: Option<mcap::Writer<BufWriter<File>>>,
    schemas: HashMap<&'static str, u16>,
    channels: HashMap<String, Channel>,
    counts: BTreeMap<String, u64>,
    span: Option<(u64, u64)>,
    total: u64,
}

impl BagWriter {
    /// Creates the file: refused with [`BagError::Exists`] when it exists (race-free: the file is
    /// created exclusively), unless `force`, which truncates it.
    pub fn create(path: &Path, force: bool) -> Result<BagWriter, BagError> {
        let io = |source| BagError::Io {
            path: path.display().to_string(),
            source,
        };
        let mut opts = std::fs::OpenOptions::new();
        opts.write(true);
        if force {
            opts.create(true).truncate(true);
        } else {
            opts.create_new(true);
        }
        let file = opts.open(path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::AlreadyExists {
                BagError::Exists {
                    path: path.display().to_string(),
                }
            } else {
                io(e)
            }
        })?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(LIBRARY)
            .compression(None)
            .create(BufWriter::with_capacity(1 << 16, file))
            .map_err(|e| mcap_err(path, e))?;
        Ok(BagWriter {
            path: path.to_path_buf(),
            inner: Some(writer),
            schemas: HashMap::new(),
            channels: HashMap::new(),
            counts: BTreeMap::new(),
            span: None,
            total: 0,
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Messages written so far.
    pub fn message_count(&self) -> u64 {
        self.total
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, BagError> {
        match self.inner.as_mut() {
            Some(w) => Ok(w),
            None => Err(BagError::Finished {
                path: self.path.display().to_string(),
            }),
        }
    }

    /// Registers `topic` with type `T` and the QoS its publisher offers (the schema on the type's
    /// first use, the channel on the topic's). Declaring a topic again with the same type does
    /// nothing; with another type it is refused ([`BagError::TopicType`]), as is a name ROS 2
    /// would refuse.
    pub fn declare<T: RosMessage>(&mut self, topic: &str, qos: Qos) -> Result<(), BagError> {
        self.channel::<T>(topic, qos).map(|_| ())
    }

    fn channel<T: RosMessage>(&mut self, topic: &str, qos: Qos) -> Result<&mut Channel, BagError> {
        if let Some(c) = self.channels.get(topic) {
            if c.ty != T::TYPE {
                return Err(BagError::TopicType {
                    path: self.path.display().to_string(),
                    topic: topic.to_string(),
                    recorded: c.ty.to_string(),
                    requested: T::TYPE.to_string(),
                });
            }
        } else {
            check_topic_name(topic).map_err(|message| BagError::TopicName {
                path: self.path.display().to_string(),
                message,
            })?;
            let path = self.path.clone();
            let schema = match self.schemas.get(T::TYPE) {
                Some(&id) => id,
                None => {
                    let def = T::definition();
                    let id = self
                        .writer()?
                        .add_schema(T::TYPE, "ros2msg", def.as_bytes())
                        .map_err(|e| mcap_err(&path, e))?;
                    self.schemas.insert(T::TYPE, id);
                    id
                }
            };
            let meta = BTreeMap::from([("offered_qos_profiles".to_string(), qos.yaml())]);
            let id = self
                .writer()?
                .add_channel(schema, topic, "cdr", &meta)
                .map_err(|e| mcap_err(&path, e))?;
            self.channels.insert(
                topic.to_string(),
                Channel {
                    id,
                    ty: T::TYPE,
                    sequence: 0,
                },
            );
            self.counts.insert(topic.to_string(), 0);
        }
        // Present: inserted above or found.
        self.channels
            .get_mut(topic)
            .ok_or_else(|| mcap_err(&self.path, "channel table lost a topic"))
    }

    /// Writes `msg` on `topic` at `log_time_ns` (also its publish time), declaring the topic with
    /// [`Qos::RELIABLE`] on first use (declare it first for another QoS).
    pub fn write<T: RosMessage>(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        msg: &T,
    ) -> Result<(), BagError> {
        let payload = msg::encode(msg);
        self.write_encoded::<T>(topic, log_time_ns, &payload)
    }

    /// Writes an already CDR-encoded payload of type `T` (with its encapsulation header), as
    /// received from DDS.
    pub fn write_encoded<T: RosMessage>(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        payload: &[u8],
    ) -> Result<(), BagError> {
        if self.inner.is_none() {
            return Err(BagError::Finished {
                path: self.path.display().to_string(),
            });
        }
        let c = self.channel::<T>(topic, Qos::RELIABLE)?;
        let header = mcap::records::MessageHeader {
            channel_id: c.id,
            sequence: c.sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        c.sequence = c.sequence.wrapping_add(1);
        let path = self.path.clone();
        self.writer()?
            .write_to_known_channel(&header, payload)
            .map_err(|e| mcap_err(&path, e))?;
        if let Some(n) = self.counts.get_mut(topic) {
            *n += 1;
        }
        self.total += 1;
        self.span = Some(match self.span {
            None => (log_time_ns, log_time_ns),
            Some((a, b)) => (a.min(log_time_ns), b.max(log_time_ns)),
        });
        Ok(())
    }

    /// Closes the open chunk (with its message index) and flushes the file, so that a process
    /// killed afterwards loses nothing written before.
    pub fn flush(&mut self) -> Result<(), BagError> {
        let path = self.path.clone();
        self.writer()?.flush().map_err(|e| mcap_err(&path, e))
    }

    /// Writes the summary and footer and closes the file. A second call returns the same
    /// summary; writes after it fail with [`BagError::Finished`].
    pub fn finish(&mut self) -> Result<BagSummary, BagError> {
        if let Some(mut w) = self.inner.take() {
            w.finish().map_err(|e| mcap_err(&self.path, e))?;
            let mut out = w.into_inner();
            std::io::Write::flush(&mut out).map_err(|source| BagError::Io {
                path: self.path.display().to_string(),
                source,
            })?;
        }
        Ok(self.summary())
    }

    /// What was written so far.
    pub fn summary(&self) -> BagSummary {
        BagSummary {
            message_count: self.total,
            topics: self
                .counts
                .iter()
                .map(|(t, &n)| {
                    let ty = self.channels.get(t).map(|c| c.ty).unwrap_or_default();
                    (t.clone(), ty.to_string(), n)
                })
                .collect(),
            span_ns: self.span,
        }
    }
}

/// A topic of a bag.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicInfo {
    /// The topic name.
    pub name: String,
    /// The ROS type (`package/msg/Name`; empty for a channel without schema).
    pub type_name: String,
    /// The message encoding (`cdr` for ROS 2).
    pub message_encoding: String,
    /// The schema encoding (`ros2msg`, `ros2idl`).
    pub schema_encoding: String,
    /// The `offered_qos_profiles` metadata (empty if absent).
    pub offered_qos_profiles: String,
    /// Messages on the topic.
    pub count: u64,
}

/// Reads a rosbag2 MCAP file: its topics and the messages of a topic, decoded.
pub struct BagReader {
    origin: String,
    bytes: Vec<u8>,
    profile: String,
    indexed: bool,
    topics: Vec<TopicInfo>,
    span: Option<(u64, u64)>,
    damage: Option<String>,
}

impl std::fmt::Debug for BagReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BagReader")
            .field("origin", &self.origin)
            .field("bytes", &self.bytes.len())
            .field("profile", &self.profile)
            .field("indexed", &self.indexed)
            .field("topics", &self.topics)
            .field("span", &self.span)
            .field("damage", &self.damage)
            .finish()
    }
}

impl BagReader {
    /// Opens a bag file (read whole into memory), of at most [`DEFAULT_MAX_BAG_BYTES`].
    pub fn open(path: &Path) -> Result<BagReader, BagError> {
        BagReader::open_limited(path, DEFAULT_MAX_BAG_BYTES)
    }

    /// Opens a bag file of at most `limit` bytes: a larger file, or one that is not a regular
    /// file (a directory, a device, a FIFO), is refused before it is read.
    pub fn open_limited(path: &Path, limit: u64) -> Result<BagReader, BagError> {
        let name = path.display().to_string();
        let io = |source| BagError::Io {
            path: name.clone(),
            source,
        };
        let meta = std::fs::metadata(path).map_err(io)?;
        if !meta.is_file() {
            return Err(BagError::Mcap {
                path: name,
                what: "not a regular file (a directory, device or FIFO); give an .mcap file".into(),
            });
        }
        if meta.len() > limit {
            return Err(BagError::TooLarge {
                path: name,
                size: meta.len(),
                limit,
            });
        }
        let mut bytes = Vec::with_capacity(meta.len() as usize);
        std::io::Read::read_to_end(
            &mut std::io::Read::take(File::open(path).map_err(io)?, limit + 1),
            &mut bytes,
        )
        .map_err(io)?;
        if bytes.len() as u64 > limit {
            return Err(BagError::TooLarge {
                path: name,
                size: bytes.len() as u64,
                limit,
            });
        }
        BagReader::from_bytes(bytes, &name)
    }

    /// Reads a bag from its bytes; `origin` names it in errors.
    pub fn from_bytes(bytes: Vec<u8>, origin: &str) -> Result<BagReader, BagError> {
        let bad = |what: String| BagError::Mcap {
            path: origin.to_string(),
            what,
        };
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(bad("not an MCAP file (no MCAP magic at the start)".into()));
        }
        check_chunks(&bytes).map_err(bad)?;
        let profile = match mcap::read::LinearReader::new_with_options(
            &bytes,
            mcap::read::Options::IgnoreEndMagic.into(),
        )
        .and_then(|mut r| r.next().transpose())
        {
            Ok(Some(mcap::records::Record::Header(h))) => h.profile,
            Ok(_) => {
                return Err(bad(
                    "the file does not start with an MCAP header record".into()
                ));
            }
            Err(e) => return Err(bad(format!("header: {e}"))),
        };
        // The summary of a finished file; a file without one (the writer was killed) or with a
        // damaged one is scanned instead.
        let summary = mcap::Summary::read(&bytes).ok().flatten();
        let mut r = BagReader {
            origin: origin.to_string(),
            bytes,
            profile,
            indexed: false,
            topics: Vec::new(),
            span: None,
            damage: None,
        };
        match summary {
            Some(s) if s.stats.is_some() => r.read_summary(&s),
            _ => r.scan(),
        }
        r.topics.sort_by(|a, b| a.name.cmp(&b.name));
        Ok(r)
    }

    fn add_channel(&mut self, c: &mcap::Channel<'_>, count: u64) {
        let (type_name, schema_encoding) = c
            .schema
            .as_ref()
            .map(|s| (s.name.clone(), s.encoding.clone()))
            .unwrap_or_default();
        if let Some(t) = self.topics.iter_mut().find(|t| t.name == c.topic) {
            t.count += count;
            return;
        }
        self.topics.push(TopicInfo {
            name: c.topic.clone(),
            type_name,
            message_encoding: c.message_encoding.clone(),
            schema_encoding,
            offered_qos_profiles: c
                .metadata
                .get("offered_qos_profiles")
                .cloned()
                .unwrap_or_default(),
            count,
        });
    }

    fn read_summary(&mut self, s: &mcap::Summary) {
        self.indexed = true;
        let counts = s
            .stats
            .as_ref()
            .map(|st| st.channel_message_counts.clone())
            .unwrap_or_default();
        let mut ids: Vec<&u16> = s.channels.keys().collect();
        ids.sort();
        for id in ids {
            let c = &s.channels[id];
            self.add_channel(c, counts.get(id).copied().unwrap_or(0));
        }
        if let Some(st) = &s.stats
            && st.message_count > 0
        {
            self.span = Some((st.message_start_time, st.message_end_time));
        }
    }

    /// The messages in file order. (Driven through `mcap`'s sans-io reader with a record length
    /// limit of the file's size: `MessageStream` has none, and a corrupted length then overflows.)
    fn stream(&self) -> Stream<'_> {
        let opts = mcap::sans_io::LinearReaderOptions::default()
            .with_record_length_limit(self.bytes.len())
            .with_skip_end_magic(!self.indexed)
            .with_validate_chunk_crcs(true);
        Stream {
            buf: &self.bytes,
            reader: mcap::sans_io::MessageReader::new_with_options(opts),
        }
    }

    /// Lists the topics by reading every message (a file without its summary); a damaged record
    /// ends the scan, keeping what came before it ([`BagReader::damage`]).
    fn scan(&mut self) {
        let mut seen: BTreeMap<u16, (mcap::Channel<'static>, u64)> = BTreeMap::new();
        let mut span: Option<(u64, u64)> = None;
        for (n, m) in self.stream().enumerate() {
            let m = match m {
                Ok(m) => m,
                Err(e) => {
                    self.damage = Some(format!(
                        "no summary, and the scan stopped after {n} messages: {e}"
                    ));
                    break;
                }
            };
            let t = m.log_time;
            span = Some(span.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
            seen.entry(m.channel.id)
                .or_insert_with(|| ((*m.channel).clone(), 0))
                .1 += 1;
        }
        for (c, count) in seen.values() {
            self.add_channel(c, *count);
        }
        self.span = span;
    }

    /// What is wrong with a file without summary that could not be scanned to its end (the
    /// topics and counts are then those of the messages before the damage); `None` for a
    /// complete or cleanly unfinished file.
    pub fn damage(&self) -> Option<&str> {
        self.damage.as_deref()
    }

    /// Where the bag came from (the path given to [`BagReader::open`]).
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// The header's profile (`ros2` for a rosbag2 file).
    pub fn profile(&self) -> &str {
        &self.profile
    }

    /// Whether the file has its summary (finished), else it was scanned.
    pub fn is_indexed(&self) -> bool {
        self.indexed
    }

    /// The topics, sorted by name (a topic on several channels counts their messages together).
    pub fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    /// A topic by name.
    pub fn topic(&self, name: &str) -> Option<&TopicInfo> {
        self.topics.iter().find(|t| t.name == name)
    }

    /// All messages.
    pub fn message_count(&self) -> u64 {
        self.topics.iter().map(|t| t.count).sum()
    }

    /// Earliest and latest log time, ns (`None` without messages).
    pub fn span_ns(&self) -> Option<(u64, u64)> {
        self.span
    }

    /// Latest minus earliest log time, ns (0 without messages).
    pub fn duration_ns(&self) -> u64 {
        self.span.map_or(0, |(a, b)| b.saturating_sub(a))
    }

    /// The messages of `topic` in file order, decoded as `T`, with their log times (ns). Refused
    /// up front when the bag has no such topic or it carries another type or encoding; a damaged
    /// record or payload ends the iteration with an error.
    pub fn messages<T: RosMessage>(&self, topic: &str) -> Result<Messages<'_, T>, BagError> {
        let Some(info) = self.topic(topic) else {
            return Err(BagError::NoTopic {
                path: self.origin.clone(),
                topic: topic.to_string(),
                known: self
                    .topics
                    .iter()
                    .map(|t| t.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        };
        if info.type_name != T::TYPE || info.message_encoding != "cdr" {
            return Err(BagError::TopicType {
                path: self.origin.clone(),
                topic: topic.to_string(),
                recorded: format!("{} ({})", info.type_name, info.message_encoding),
                requested: format!("{} (cdr)", T::TYPE),
            });
        }
        Ok(Messages {
            reader: self,
            topic: topic.to_string(),
            stream: Some(self.stream()),
            index: 0,
            _t: std::marker::PhantomData,
        })
    }

    /// [`BagReader::messages`], collected.
    pub fn read_all<T: RosMessage>(&self, topic: &str) -> Result<Vec<(u64, T)>, BagError> {
        self.messages::<T>(topic)?.collect()
    }
}

/// Checks that every record inside each chunk of the data section lies within its chunk, before
/// `mcap` reads the file: its reader subtracts a record's length from what remains of an
/// uncompressed chunk without checking (an overflow on a corrupted length). Records are walked by
/// their opcode and length (MCAP spec: opcode `u8`, length `u64`, body); a chunk (`0x06`) is
/// message start and end time, uncompressed size (`u64` each), CRC (`u32`), compression (a `u32`
/// length and the bytes), then its records as a `u64` length and the bytes. Stops quietly where
/// the file ends (a truncated file is the reader's to report) and at the data end record (`0x0F`).
fn check_chunks(bytes: &[u8]) -> Result<(), String> {
    const CHUNK: u8 = 0x06;
    const DATA_END: u8 = 0x0F;
    let u64_at = |p: usize| -> Option<u64> {
        Some(u64::from_le_bytes(
            bytes.get(p..p.checked_add(8)?)?.try_into().ok()?,
        ))
    };
    let u32_at = |p: usize| -> Option<u32> {
        Some(u32::from_le_bytes(
            bytes.get(p..p.checked_add(4)?)?.try_into().ok()?,
        ))
    };
    let mut pos = mcap::MAGIC.len();
    while let (Some(&op), Some(len)) = (bytes.get(pos), u64_at(pos + 1)) {
        if op == DATA_END {
            return Ok(());
        }
        let body = pos + 9;
        let end = usize::try_from(len)
            .ok()
            .and_then(|l| body.checked_add(l))
            .ok_or_else(|| format!("record {op:#04x} at byte {pos} has length {len}"))?;
        if op == CHUNK {
            let bad = |what: &str| format!("chunk at byte {pos}: {what}");
            // Times and sizes (24 bytes), the CRC (4), then the compression string.
            let Some(clen) = u32_at(body + 28) else {
                return Ok(());
            };
            let records_len_at = (body + 32)
                .checked_add(clen as usize)
                .filter(|&p| p + 8 <= end)
                .ok_or_else(|| bad("its compression name overruns it"))?;
            let compression = bytes.get(body + 32..records_len_at).unwrap_or_default();
            let Some(rlen) = u64_at(records_len_at) else {
                return Ok(());
            };
            let start = records_len_at + 8;
            let records_end = usize::try_from(rlen)
                .ok()
                .and_then(|l| start.checked_add(l))
                .filter(|&e| e <= end)
                .ok_or_else(|| bad(&format!("its records' length {rlen} overruns it")))?;
            if compression.is_empty() {
                let mut p = start;
                while p < records_end {
                    let rec = u64_at(p + 1)
                        .filter(|_| p + 9 <= records_end)
                        .and_then(|l| usize::try_from(l).ok())
                        .and_then(|l| (p + 9).checked_add(l))
                        .filter(|&e| e <= records_end);
                    match rec {
                        Some(e) => p = e,
                        None if p + 9 > bytes.len() => return Ok(()),
                        None => {
                            return Err(bad(&format!("the record at byte {p} overruns the chunk")));
                        }
                    }
                }
            }
        }
        pos = end;
    }
    Ok(())
}

/// An MCAP file's messages in file order, from its bytes.
struct Stream<'a> {
    buf: &'a [u8],
    reader: mcap::sans_io::MessageReader,
}

impl Iterator for Stream<'_> {
    type Item = mcap::McapResult<mcap::Message<'static>>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            match self.reader.next_event()? {
                Ok(mcap::sans_io::MessageReadEvent::ReadRequest(need)) => {
                    let n = need.min(self.buf.len());
                    self.reader.insert(n).copy_from_slice(&self.buf[..n]);
                    // 0 bytes: the end of the file.
                    self.reader.notify_read(n);
                    self.buf = &self.buf[n..];
                }
                Ok(mcap::sans_io::MessageReadEvent::Message(m)) => return Some(Ok(m)),
                Err(e) => return Some(Err(e)),
            }
        }
    }
}

/// The decoded messages of one topic ([`BagReader::messages`]): `(log_time_ns, message)`.
pub struct Messages<'a, T> {
    reader: &'a BagReader,
    topic: String,
    stream: Option<Stream<'a>>,
    index: u64,
    _t: std::marker::PhantomData<T>,
}

impl<T: RosMessage> Iterator for Messages<'_, T> {
    type Item = Result<(u64, T), BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let m = match self.stream.as_mut()?.next()? {
                Ok(m) => m,
                Err(e) => {
                    // One error ends the iteration (the stream cannot resynchronise).
                    self.stream = None;
                    return Some(Err(BagError::Mcap {
                        path: self.reader.origin.clone(),
                        what: format!("topic {}, after message {}: {e}", self.topic, self.index),
                    }));
                }
            };
            if m.channel.topic != self.topic {
                continue;
            }
            let index = self.index;
            self.index += 1;
            return Some(
                msg::decode::<T>(&m.data)
                    .map(|v| (m.log_time, v))
                    .map_err(|source| {
                        self.stream = None;
                        BagError::Decode {
                            path: self.reader.origin.clone(),
                            topic: self.topic.clone(),
                            index,
                            log_time_ns: m.log_time,
                            source,
                        }
                    }),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{Header, JointState, StringMsg};

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("tandem-ros-bag-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join(name);
        let _ = std::fs::remove_file(&p);
        p
    }

    fn js(t: f64, q: f64) -> JointState {
        JointState {
            header: Header::at(t, ""),
            name: vec!["j1".into(), "j2".into()],
            position: vec![q, -q],
            velocity: vec![0.0, 0.0],
            effort: vec![],
        }
    }

    fn sample(path: &Path) -> BagSummary {
        let mut b = BagWriter::create(path, false).unwrap();
        b.declare::<JointState>("/joint_states", Qos::SENSOR_DATA)
            .unwrap();
        for k in 0..50u64 {
            b.write(
                "/joint_states",
                k * 10_000_000,
                &js(k as f64 * 0.01, k as f64),
            )
            .unwrap();
            if k % 10 == 0 {
                let s = StringMsg {
                    data: format!("tick {k}"),
                };
                b.write("/tts/say", k * 10_000_000, &s).unwrap();
            }
        }
        b.finish().unwrap()
    }

    #[test]
    fn writes_and_reads_back_topics_types_counts_and_values() {
        let p = tmp("rt.mcap");
        let s = sample(&p);
        assert_eq!(s.message_count, 55);
        assert_eq!(s.span_ns, Some((0, 490_000_000)));
        let r = BagReader::open(&p).unwrap();
        assert!(r.is_indexed());
        assert_eq!(r.profile(), "ros2");
        assert_eq!(r.message_count(), 55);
        assert_eq!(r.duration_ns(), 490_000_000);
        let t = r.topic("/joint_states").unwrap();
        assert_eq!(
            (t.type_name.as_str(), t.count),
            ("sensor_msgs/msg/JointState", 50)
        );
        assert_eq!(t.schema_encoding, "ros2msg");
        assert_eq!(t.message_encoding, "cdr");
        assert!(t.offered_qos_profiles.contains("reliability: 2"));
        assert!(
            r.topic("/tts/say")
                .unwrap()
                .offered_qos_profiles
                .contains("reliability: 1")
        );
        let all = r.read_all::<JointState>("/joint_states").unwrap();
        assert_eq!(all.len(), 50);
        assert_eq!(all[7].0, 70_000_000);
        assert_eq!(all[7].1, js(0.07, 7.0));
        let said = r.read_all::<StringMsg>("/tts/say").unwrap();
        assert_eq!(said[3].1.data, "tick 30");
    }

    #[test]
    fn refuses_to_overwrite_without_force_and_a_topic_of_two_types() {
        let p = tmp("exists.mcap");
        std::fs::write(&p, b"keep me").unwrap();
        let e = BagWriter::create(&p, false).err().unwrap();
        assert!(matches!(e, BagError::Exists { .. }), "{e}");
        assert!(e.to_string().contains("--force"));
        assert_eq!(std::fs::read(&p).unwrap(), b"keep me");
        let mut b = BagWriter::create(&p, true).unwrap();
        b.write("/a", 1, &StringMsg::default()).unwrap();
        let e = b.write("/a", 2, &js(0.0, 0.0)).unwrap_err();
        assert!(
            e.to_string()
                .contains("topic /a carries std_msgs/msg/String, not sensor_msgs/msg/JointState"),
            "{e}"
        );
        assert!(matches!(
            b.write("a/b", 3, &StringMsg::default()),
            Err(BagError::TopicName { .. })
        ));
        b.finish().unwrap();
        assert!(matches!(
            b.write("/a", 4, &StringMsg::default()),
            Err(BagError::Finished { .. })
        ));
        // A second finish is harmless.
        assert_eq!(b.finish().unwrap().message_count, 1);
        let r = BagReader::open(&p).unwrap();
        assert_eq!(r.message_count(), 1);
        let e = r.read_all::<JointState>("/a").unwrap_err();
        assert!(matches!(e, BagError::TopicType { .. }), "{e}");
        let e = r.read_all::<JointState>("/nope").unwrap_err();
        assert!(
            e.to_string().contains("no topic /nope (the bag has /a)"),
            "{e}"
        );
    }

    #[test]
    fn a_dropped_writer_leaves_a_finished_file() {
        let p = tmp("dropped.mcap");
        {
            let mut b = BagWriter::create(&p, false).unwrap();
            for k in 0..10 {
                b.write(
                    "/s",
                    k,
                    &StringMsg {
                        data: k.to_string(),
                    },
                )
                .unwrap();
            }
        }
        let r = BagReader::open(&p).unwrap();
        assert!(r.is_indexed());
        assert_eq!(r.read_all::<StringMsg>("/s").unwrap()[9].1.data, "9");
    }

    #[test]
    fn an_unfinished_file_is_scanned_up_to_its_last_flush() {
        let p = tmp("killed.mcap");
        let mut b = BagWriter::create(&p, false).unwrap();
        for k in 0..20 {
            b.write(
                "/s",
                k,
                &StringMsg {
                    data: k.to_string(),
                },
            )
            .unwrap();
        }
        b.flush().unwrap();
        // What a killed process leaves: the file as flushed, no summary, no footer.
        let bytes = std::fs::read(&p).unwrap();
        let r = BagReader::from_bytes(bytes, "killed.mcap").unwrap();
        assert!(!r.is_indexed());
        assert_eq!(r.topic("/s").unwrap().count, 20);
        assert_eq!(r.span_ns(), Some((0, 19)));
        assert_eq!(r.damage(), None);
        drop(b);
        // Cut inside the chunk (written as it fills): the messages before the cut, and the damage.
        let finished = std::fs::read(&p).unwrap();
        let r = BagReader::from_bytes(finished[..finished.len() / 2].to_vec(), "cut.mcap").unwrap();
        let n = r.message_count();
        assert!(n > 0 && n < 20, "{n}");
        let d = r.damage().unwrap();
        assert!(d.contains(&format!("stopped after {n} messages")), "{d}");
        let got = r.messages::<StringMsg>("/s").unwrap();
        let (ok, bad): (Vec<_>, Vec<_>) = got.partition(|m| m.is_ok());
        assert_eq!((ok.len() as u64, bad.len()), (n, 1));
        let e = bad[0].as_ref().unwrap_err().to_string();
        assert!(e.starts_with("cut.mcap: topic /s, after message"), "{e}");
    }

    #[test]
    fn garbage_is_an_error_naming_the_file() {
        let e = BagReader::from_bytes(b"hello".to_vec(), "x.mcap").unwrap_err();
        assert!(e.to_string().starts_with("x.mcap: not an MCAP file"), "{e}");
        let e = BagReader::open(Path::new("/nonexistent/x.mcap")).unwrap_err();
        assert!(e.to_string().starts_with("/nonexistent/x.mcap: "), "{e}");
        let e = BagReader::open(Path::new("/dev/zero")).unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
        let p = tmp("big.mcap");
        sample(&p);
        let e = BagReader::open_limited(&p, 100).unwrap_err();
        assert!(matches!(e, BagError::TooLarge { limit: 100, .. }), "{e}");
    }

    #[test]
    fn qos_yaml_has_the_rosbag2_keys() {
        let y = Qos::SENSOR_DATA.yaml();
        for k in [
            "- history: 1\n",
            "  depth: 5\n",
            "  reliability: 2\n",
            "  durability: 2\n",
            "  deadline:\n    sec: 0\n    nsec: 0\n",
            "  liveliness: 1\n",
            "  avoid_ros_namespace_conventions: false",
        ] {
            assert!(y.contains(k), "{k:?} missing in\n{y}");
        }
    }
}
