//! The node, its publishers and subscriptions, and the type check of discovery.

use super::{DdsError, Qos, dds_topic_name, dds_type_name, message_type_name, ros_type_name};
use crate::config::RosConfig;
use crate::msg::RosMessage;
use futures::{Stream, pin_mut};
use ros2_client::dds::rustdds::{DomainParticipant, DomainParticipantBuilder, GUID, RTPSEntity};
use ros2_client::{Context, Name, NodeName, NodeOptions, WriteError};
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::task::{Poll, Wake, Waker};
use std::thread::{self, JoinHandle, Thread};
use std::time::{Duration, Instant};

/// A DDS participant that discovers and talks on `127.0.0.1` only (see the module doc of
/// [`crate::dds`] for what that means on the wire): RustDDS's `with_only_networks([127.0.0.1])`
/// (no multicast socket, loopback locators only) with its same-host unicast SPDP to the
/// well-known ports on `127.0.0.1`.
pub fn loopback_participant(domain: u16) -> Result<DomainParticipant, DdsError> {
    DomainParticipantBuilder::new(domain)
        .with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)])
        .same_host_loopback(true)
        .build()
        .map_err(|e| DdsError::Participant {
            domain,
            reason: e.to_string(),
        })
}

/// A topic this node publishes or subscribes, for the type check.
#[derive(Clone, Debug)]
struct Endpoint {
    topic: String,
    dds_topic: String,
    ty: &'static str,
    dds_type: String,
}

/// An endpoint of another participant, as discovery describes it.
struct Remote {
    dds_topic: String,
    dds_type: String,
    guid: GUID,
    kind: &'static str,
    locators: Vec<SocketAddr>,
}

/// A remote endpoint on one of our topic names with another type: the DDS form of ROS 2's
/// "topic with the wrong type". RustDDS matches endpoints by topic name alone, so such a writer's
/// samples reach our subscription (and are refused there as [`DdsError::Decode`]); CycloneDDS
/// and Fast DDS refuse the match. Either way the node should say so.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TypeConflict {
    /// The ROS 2 topic.
    pub topic: String,
    /// Our ROS 2 type.
    pub ours: &'static str,
    /// Their type, in ROS 2 form when it is a ROS 2 type (`pkg/msg/Name`), else as DDS names it.
    pub theirs: String,
    /// `publisher` or `subscription`: what the remote endpoint is.
    pub remote: &'static str,
    /// The remote endpoint's GUID (RTPS 8.2.4), hex.
    pub guid: String,
}

impl TypeConflict {
    /// One line per conflict.
    pub(crate) fn describe_all(all: &[TypeConflict]) -> String {
        all.iter()
            .map(|c| c.to_string())
            .collect::<Vec<_>>()
            .join("; ")
    }
}

impl std::fmt::Display for TypeConflict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "topic {}: a remote {} {} has type {}, this node uses {}",
            self.topic, self.remote, self.guid, self.theirs, self.ours
        )
    }
}

/// A ROS 2 node on a loopback-only DDS participant (see [`crate::dds`]).
///
/// Publishers and subscriptions are created through `&mut self`, then owned by the caller and
/// usable from any thread; the node itself only keeps the ROS graph (`ros_discovery_info`) and
/// the type check. Dropping the node (or [`RosNode::shutdown`]) stops and joins its spinner
/// thread; RustDDS's own threads end when the last publisher, subscription and node of the
/// participant are dropped.
pub struct RosNode {
    name: String,
    domain: u16,
    // Field order is drop order: the node (announces its removal) before the context.
    node: ros2_client::Node,
    context: Context,
    spinner: Option<JoinHandle<()>>,
    endpoints: Vec<Endpoint>,
}

impl RosNode {
    /// A node named `name` (a ROS 2 base name, in the root namespace) on `config.domain_id`.
    pub fn new(name: &str, config: &RosConfig) -> Result<RosNode, DdsError> {
        RosNode::with_domain(name, config.domain_id)
    }

    /// A node named `name` on DDS domain `domain` (ROS_DOMAIN_ID, 0..=232).
    pub fn with_domain(name: &str, domain: u16) -> Result<RosNode, DdsError> {
        let node_err = |reason: String| DdsError::Node {
            name: name.to_string(),
            reason,
        };
        if domain > 232 {
            return Err(node_err(format!(
                "domain id {domain} is not a ROS 2 domain (0..=232)"
            )));
        }
        let node_name = NodeName::new("/", name)
            .map_err(|e| node_err(format!("not a ROS 2 node name: {e:?}")))?;
        let participant = loopback_participant(domain)?;
        let context =
            Context::from_domain_participant(participant).map_err(|e| DdsError::Participant {
                domain,
                reason: e.to_string(),
            })?;
        // No rosout and no parameter services: tandem logs to JSON Lines and has no parameters.
        let options = NodeOptions::new()
            .enable_rosout(false)
            .start_parameter_services(false);
        let mut node = context
            .new_node(node_name, options)
            .map_err(|e| node_err(e.to_string()))?;
        let spinner = node.spinner().map_err(|e| node_err(e.to_string()))?;
        let handle = thread::Builder::new()
            .name(format!("spin {name}"))
            .spawn(move || {
                // Ends when the node's stop signal arrives (stop_spinner or the node's drop).
                let _ = futures::executor::block_on(spinner.spin());
            })
            .map_err(|e| node_err(format!("cannot start the spinner thread: {e}")))?;
        Ok(RosNode {
            name: name.to_string(),
            domain,
            node,
            context,
            spinner: Some(handle),
            endpoints: Vec::new(),
        })
    }

    /// The node's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The DDS domain.
    pub fn domain(&self) -> u16 {
        self.domain
    }

    fn endpoint<T: RosMessage>(&self, topic: &str) -> Result<Endpoint, DdsError> {
        Ok(Endpoint {
            topic: topic.to_string(),
            dds_topic: dds_topic_name(topic)?,
            ty: T::TYPE,
            dds_type: dds_type_name(T::TYPE)?,
        })
    }

    fn dds_topic<T: RosMessage>(
        &self,
        topic: &str,
        qos: Qos,
        what: &'static str,
    ) -> Result<ros2_client::dds::rustdds::Topic, DdsError> {
        let name = Name::parse(topic).map_err(|e| DdsError::TopicName {
            topic: topic.to_string(),
            reason: format!("{e:?}"),
        })?;
        self.node
            .create_topic(&name, message_type_name(T::TYPE)?, &qos.profile())
            .map_err(|e| DdsError::Create {
                topic: topic.to_string(),
                ty: T::TYPE,
                what,
                reason: e.to_string(),
            })
    }

    /// A publisher of `T` on the ROS 2 topic `topic` (absolute name) with `qos`.
    pub fn publisher<T: RosMessage + 'static>(
        &mut self,
        topic: &str,
        qos: Qos,
    ) -> Result<RosPublisher<T>, DdsError> {
        let endpoint = self.endpoint::<T>(topic)?;
        let t = self.dds_topic::<T>(topic, qos, "publisher")?;
        let inner = self
            .node
            .create_publisher::<T>(&t, Some(qos.profile()))
            .map_err(|e| DdsError::Create {
                topic: topic.to_string(),
                ty: T::TYPE,
                what: "publisher",
                reason: e.to_string(),
            })?;
        self.endpoints.push(endpoint);
        Ok(RosPublisher {
            inner,
            topic: topic.to_string(),
            depth: qos.depth(),
        })
    }

    /// A subscription to `T` on the ROS 2 topic `topic` (absolute name) with `qos`.
    pub fn subscription<T: RosMessage + 'static>(
        &mut self,
        topic: &str,
        qos: Qos,
    ) -> Result<RosSubscription<T>, DdsError> {
        let endpoint = self.endpoint::<T>(topic)?;
        let t = self.dds_topic::<T>(topic, qos, "subscription")?;
        let inner = self
            .node
            .create_subscription::<T>(&t, Some(qos.profile()))
            .map_err(|e| DdsError::Create {
                topic: topic.to_string(),
                ty: T::TYPE,
                what: "subscription",
                reason: e.to_string(),
            })?;
        self.endpoints.push(endpoint);
        Ok(RosSubscription {
            inner,
            topic: topic.to_string(),
            received: AtomicU64::new(0),
            rejected: AtomicU64::new(0),
            last_rejection: Mutex::new(None),
        })
    }

    /// The endpoints of other participants that discovery knows (SEDP publications and
    /// subscriptions, RTPS 8.5.4), from RustDDS's discovery database.
    fn remote_endpoints(&self) -> Vec<Remote> {
        let dp = self.context.domain_participant();
        let own = dp.guid().prefix;
        let addrs = |u: &[_], m: &[_]| {
            u.iter()
                .chain(m)
                .map(|l| SocketAddr::from(*l))
                .collect::<Vec<_>>()
        };
        let mut out = Vec::new();
        for w in dp.discovered_writers() {
            let (t, p) = (&w.publication_topic_data, &w.writer_proxy);
            out.push(Remote {
                dds_topic: t.topic_name.clone(),
                dds_type: t.type_name.clone(),
                guid: p.remote_writer_guid,
                kind: "publisher",
                locators: addrs(&p.unicast_locator_list, &p.multicast_locator_list),
            });
        }
        for r in dp.discovered_readers() {
            let (t, p) = (&r.subscription_topic_data, &r.reader_proxy);
            out.push(Remote {
                dds_topic: t.topic_name().clone(),
                dds_type: t.type_name().clone(),
                guid: p.remote_reader_guid,
                kind: "subscription",
                locators: addrs(&p.unicast_locator_list, &p.multicast_locator_list),
            });
        }
        out.retain(|r| r.guid.prefix != own);
        out
    }

    /// Remote endpoints (of other participants) that discovery shows on the topic names of this
    /// node's publishers and subscriptions with a different type name. Reads RustDDS's discovery
    /// database: cheap, but it takes a lock, so call it from a housekeeping thread (once a
    /// second, say), not from a 1 kHz loop.
    pub fn type_conflicts(&self) -> Vec<TypeConflict> {
        let mut out = Vec::new();
        for r in self.remote_endpoints() {
            for e in self.endpoints.iter().filter(|e| e.dds_topic == r.dds_topic) {
                let c = TypeConflict {
                    topic: e.topic.clone(),
                    ours: e.ty,
                    theirs: ros_type_name(&r.dds_type),
                    remote: r.kind,
                    guid: format!("{:?}", r.guid),
                };
                if e.dds_type != r.dds_type && !out.contains(&c) {
                    out.push(c);
                }
            }
        }
        out
    }

    /// `Err(DdsError::TypeConflict)` listing every [`RosNode::type_conflicts`], if any.
    pub fn check_types(&self) -> Result<(), DdsError> {
        let c = self.type_conflicts();
        if c.is_empty() {
            Ok(())
        } else {
            Err(DdsError::TypeConflict(c))
        }
    }

    fn remote_count<T: RosMessage>(&self, topic: &str, kind: &str) -> usize {
        let (Ok(dds_topic), Ok(dds_type)) = (dds_topic_name(topic), dds_type_name(T::TYPE)) else {
            return 0;
        };
        self.remote_endpoints()
            .iter()
            .filter(|r| r.kind == kind && r.dds_topic == dds_topic && r.dds_type == dds_type)
            .count()
    }

    /// How many publishers of `T` on `topic` other participants have (from discovery).
    pub fn remote_publishers<T: RosMessage>(&self, topic: &str) -> usize {
        self.remote_count::<T>(topic, "publisher")
    }

    /// How many subscriptions to `T` on `topic` other participants have (from discovery).
    pub fn remote_subscriptions<T: RosMessage>(&self, topic: &str) -> usize {
        self.remote_count::<T>(topic, "subscription")
    }

    /// Waits (polling discovery every 10 ms) until other participants have at least `n`
    /// subscriptions to `T` on `topic`; `false` after `timeout`. A publisher's samples are only
    /// delivered to subscriptions matched before they are written (volatile durability).
    pub fn wait_for_subscriptions<T: RosMessage>(
        &self,
        topic: &str,
        n: usize,
        timeout: Duration,
    ) -> bool {
        wait_until(timeout, || self.remote_subscriptions::<T>(topic) >= n)
    }

    /// Waits until other participants have at least `n` publishers of `T` on `topic`; `false`
    /// after `timeout`.
    pub fn wait_for_publishers<T: RosMessage>(
        &self,
        topic: &str,
        n: usize,
        timeout: Duration,
    ) -> bool {
        wait_until(timeout, || self.remote_publishers::<T>(topic) >= n)
    }

    /// Every locator (address and port, RTPS 9.3.2) that discovered remote endpoints advertise,
    /// unicast and multicast: what this participant may send user data to. With loopback-only
    /// peers, all of them are `127.0.0.1` unicast.
    pub fn peer_locators(&self) -> Vec<SocketAddr> {
        let mut out: Vec<SocketAddr> = self
            .remote_endpoints()
            .into_iter()
            .flat_map(|r| r.locators)
            .collect();
        out.sort();
        out.dedup();
        out
    }

    /// Stops the spinner and joins its thread (also done on drop).
    pub fn shutdown(mut self) {
        self.stop();
    }

    fn stop(&mut self) {
        if let Some(h) = self.spinner.take() {
            self.node.stop_spinner();
            let _ = h.join();
        }
    }
}

impl Drop for RosNode {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Polls `done` every 10 ms until it holds (`true`) or `timeout` passes (`false`).
fn wait_until(timeout: Duration, mut done: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + timeout;
    loop {
        if done() {
            return true;
        }
        if Instant::now() >= end {
            return false;
        }
        thread::sleep(Duration::from_millis(10));
    }
}

/// A typed ROS 2 publisher (a keyless DDS DataWriter, CDR little endian).
pub struct RosPublisher<T: RosMessage> {
    inner: ros2_client::Publisher<T>,
    topic: String,
    depth: usize,
}

impl<T: RosMessage> RosPublisher<T> {
    /// The ROS 2 topic.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// Writes one sample, stamped with the current time as its DDS source timestamp. Never
    /// blocks: a reliable publisher whose window is full returns [`DdsError::WouldBlock`].
    pub fn publish(&self, msg: T) -> Result<(), DdsError> {
        self.inner.publish(msg).map_err(|e| match e {
            WriteError::WouldBlock { .. } => DdsError::WouldBlock {
                topic: self.topic.clone(),
                ty: T::TYPE,
                depth: self.depth,
            },
            other => DdsError::Publish {
                topic: self.topic.clone(),
                ty: T::TYPE,
                reason: other.to_string(),
            },
        })
    }
}

/// A received sample and what DDS says about it.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample<T> {
    /// The message.
    pub msg: T,
    /// The publisher's DDS source timestamp (RTPS INFO_TS), nanoseconds since the Unix epoch.
    pub source_time_ns: Option<i64>,
    /// The publisher's sequence number of this sample (RTPS 8.3.5.4).
    pub sequence: i64,
    /// The publisher's GID (its DDS writer GUID, 16 bytes).
    pub publisher: [u8; 16],
}

/// What a subscription has seen so far.
#[derive(Clone, Debug)]
pub struct SubscriptionStats {
    /// Samples decoded and handed out.
    pub received: u64,
    /// Samples that did not decode and were dropped.
    pub rejected: u64,
    /// Why the last rejected sample was rejected.
    pub last_rejection: Option<DdsError>,
}

/// A typed ROS 2 subscription (a keyless DDS DataReader). Samples that do not decode as `T` (a
/// publisher of another type on the topic name, a corrupt payload) are dropped and counted, never
/// a panic ([`RosSubscription::stats`]).
pub struct RosSubscription<T: RosMessage> {
    inner: ros2_client::Subscription<T>,
    topic: String,
    received: AtomicU64,
    rejected: AtomicU64,
    last_rejection: Mutex<Option<DdsError>>,
}

/// Wakes a parked thread (the waker RustDDS calls when a sample arrives).
struct Unpark(Thread);

impl Wake for Unpark {
    fn wake(self: Arc<Self>) {
        self.0.unpark();
    }
    fn wake_by_ref(self: &Arc<Self>) {
        self.0.unpark();
    }
}

impl<T: RosMessage + 'static> RosSubscription<T> {
    /// The ROS 2 topic.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    fn reject(&self, reason: String) {
        self.rejected.fetch_add(1, Ordering::Relaxed);
        let e = DdsError::Decode {
            topic: self.topic.clone(),
            ty: T::TYPE,
            reason,
        };
        if let Ok(mut l) = self.last_rejection.lock() {
            *l = Some(e);
        }
    }

    fn accept(&self, (msg, info): (T, ros2_client::MessageInfo)) -> Sample<T> {
        self.received.fetch_add(1, Ordering::Relaxed);
        let mut publisher = [0u8; 16];
        let gid = info.publisher_gid();
        let bytes = gid.as_bytes();
        let n = bytes.len().min(16);
        publisher[..n].copy_from_slice(&bytes[..n]);
        Sample {
            msg,
            source_time_ns: info.source_timestamp().map(|t| t.to_nanos()),
            sequence: info.sequence_number(),
            publisher,
        }
    }

    /// Every sample queued now (at most the history depth per publisher), oldest first, without
    /// waiting.
    pub fn take(&self) -> Vec<Sample<T>> {
        let mut out = Vec::new();
        // Bounded: the reader's history is a few samples; a stream of errors cannot spin forever.
        for _ in 0..10_000 {
            match self.inner.take() {
                Ok(Some(s)) => out.push(self.accept(s)),
                Ok(None) => break,
                Err(ros2_client::ReadError::Deserialization { reason }) => self.reject(reason),
                Err(e) => {
                    self.reject(e.to_string());
                    break;
                }
            }
        }
        out
    }

    /// The newest queued sample (older ones are dropped), without waiting.
    pub fn take_latest(&self) -> Option<Sample<T>> {
        self.take().pop()
    }

    /// The next sample, waiting at most `timeout` (the thread parks until RustDDS's waker, no
    /// polling); `None` when none came.
    pub fn recv_timeout(&self, timeout: Duration) -> Option<Sample<T>> {
        let deadline = Instant::now() + timeout;
        let waker = Waker::from(Arc::new(Unpark(thread::current())));
        let mut cx = std::task::Context::from_waker(&waker);
        let stream = self.inner.async_stream();
        pin_mut!(stream);
        loop {
            match stream.as_mut().poll_next(&mut cx) {
                Poll::Ready(Some(Ok(s))) => return Some(self.accept(s)),
                Poll::Ready(Some(Err(ros2_client::ReadError::Deserialization { reason }))) => {
                    self.reject(reason)
                }
                Poll::Ready(Some(Err(e))) => {
                    self.reject(e.to_string());
                    return None;
                }
                Poll::Ready(None) => return None,
                Poll::Pending => {
                    let now = Instant::now();
                    if now >= deadline {
                        return None;
                    }
                    thread::park_timeout(deadline - now);
                }
            }
        }
    }

    /// Counts of samples received and rejected, and the last rejection.
    pub fn stats(&self) -> SubscriptionStats {
        SubscriptionStats {
            received: self.received.load(Ordering::Relaxed),
            rejected: self.rejected.load(Ordering::Relaxed),
            last_rejection: self.last_rejection.lock().ok().and_then(|l| l.clone()),
        }
    }
}
