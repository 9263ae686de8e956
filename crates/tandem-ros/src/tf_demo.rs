//! Kinesthetic demonstrations from rosbag2 MCAP bags: the pose of a tip link over time, seen in
//! named task frames, from the bag's `/tf` (and `/tf_static`), as a task-parameterized
//! demonstration of `tandem-motion` ([`tandem_motion::TpDemoSet`]).
//!
//! **The tf tree.** Every `tf2_msgs/TFMessage` on `/tf` holds transforms parent ← child stamped
//! by their header; `/tf_static` transforms hold for all time. A frame's pose in the tree's root
//! is the product of the transforms along its chain of parents, each interpolated at the sample
//! time (translation linearly, rotation by slerp between the two stamped transforms around it;
//! held before the first and after the last). The tip and every frame asked for must hang from the
//! same root ([`TfDemoError::NoFrame`], [`TfDemoError::NotConnected`] otherwise, naming the bag
//! and the frame and listing the frames the bag has); a child given two parents is an error.
//!
//! **The samples.** Uniform in time at `dt` (default: the median step of the tip's own transform
//! stamps), over the span where every chain has data: the tip's position and orientation in the
//! root, the frames' poses in the root (a frame named `NAME@start` is `NAME`'s pose at the first
//! sample, held: the object as it was before the demonstration moved it). Velocities are central
//! differences ([`tandem_motion::PoseTrack::to_tp_demo`]).

use crate::bag::{BagError, BagReader};
use crate::msg::{TFMessage, Transform};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::collections::BTreeMap;
use std::path::Path;
use tandem_motion::named::FramePose;
use tandem_motion::{PoseTrack, TpDemoSet};

/// What to read from a bag.
#[derive(Clone, Debug)]
pub struct TfDemoOptions {
    /// The tf topic (default `/tf`).
    pub topic: String,
    /// The static tf topic, read when the bag has it (default `/tf_static`).
    pub static_topic: String,
    /// The task frames, in order (`NAME` or `NAME@start`).
    pub frames: Vec<String>,
    /// The end-effector link.
    pub tip: String,
    /// Sample period, seconds (`None`: the median step of the tip's stamps).
    pub dt: Option<f64>,
    /// Most samples per demonstration (a bound on the resampling).
    pub max_samples: usize,
}

impl TfDemoOptions {
    /// `/tf`, `/tf_static`, these frames and tip, `dt` from the stamps, at most 10^6 samples.
    pub fn new(frames: Vec<String>, tip: impl Into<String>) -> TfDemoOptions {
        TfDemoOptions {
            topic: "/tf".into(),
            static_topic: "/tf_static".into(),
            frames,
            tip: tip.into(),
            dt: None,
            max_samples: 1_000_000,
        }
    }
}

/// Errors of reading a demonstration from a bag; each names the bag.
#[derive(Debug, thiserror::Error)]
pub enum TfDemoError {
    /// The bag cannot be read (or has no tf topic).
    #[error(transparent)]
    Bag(#[from] BagError),
    /// A frame (or the tip) is not on the bag's tf.
    #[error("{path}: {role} {frame:?} is not on {topic} (the bag's frames: {known})")]
    NoFrame {
        /// The bag.
        path: String,
        /// `frame` or `tip`.
        role: &'static str,
        /// The frame asked for.
        frame: String,
        /// The tf topic.
        topic: String,
        /// The frames the bag has.
        known: String,
    },
    /// A frame and the tip are in different tf trees.
    #[error(
        "{path}: frame {frame:?} (root {frame_root:?}) is not connected to tip {tip:?} (root {tip_root:?})"
    )]
    NotConnected {
        /// The bag.
        path: String,
        /// The frame.
        frame: String,
        /// Its tree's root.
        frame_root: String,
        /// The tip.
        tip: String,
        /// The tip's tree's root.
        tip_root: String,
    },
    /// Anything else wrong with the bag's tf or the options.
    #[error("{path}: {msg}")]
    Invalid {
        /// The bag.
        path: String,
        /// What is wrong.
        msg: String,
    },
}

/// Stamped transforms parent ← child of one child frame.
struct Edge {
    parent: String,
    /// (time s, transform), sorted by time; one entry with time -inf for a static transform.
    samples: Vec<(f64, Isometry3<f64>)>,
}

fn iso(t: &Transform) -> Option<Isometry3<f64>> {
    let r = &t.rotation;
    let v = &t.translation;
    let q = nalgebra::Quaternion::new(r.w, r.x, r.y, r.z);
    let all = [v.x, v.y, v.z, r.w, r.x, r.y, r.z];
    if all.iter().any(|x| !x.is_finite()) || (q.norm() - 1.0).abs() > 0.01 {
        return None;
    }
    Some(Isometry3::from_parts(
        Translation3::new(v.x, v.y, v.z),
        UnitQuaternion::from_quaternion(q),
    ))
}

impl Edge {
    fn at(&self, t: f64) -> Isometry3<f64> {
        let s = &self.samples;
        let i = s.partition_point(|(ti, _)| *ti <= t);
        if i == 0 {
            return s[0].1;
        }
        if i == s.len() {
            return s[s.len() - 1].1;
        }
        let (t0, a) = &s[i - 1];
        let (t1, b) = &s[i];
        let w = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        let p: Vector3<f64> = a.translation.vector.lerp(&b.translation.vector, w);
        let q = a
            .rotation
            .try_slerp(&b.rotation, w, 1e-12)
            .unwrap_or(a.rotation);
        Isometry3::from_parts(Translation3::from(p), q)
    }

    fn span(&self) -> (f64, f64) {
        (self.samples[0].0, self.samples[self.samples.len() - 1].0)
    }
}

/// The tf tree of a bag.
struct Tree {
    edges: BTreeMap<String, Edge>,
}

impl Tree {
    fn chain(&self, frame: &str) -> (Vec<&Edge>, String) {
        let mut out = Vec::new();
        let mut f = frame.to_string();
        while let Some(e) = self.edges.get(&f) {
            out.push(e);
            f = e.parent.clone();
            if out.len() > self.edges.len() {
                break;
            }
        }
        out.reverse();
        (out, f)
    }

    fn known(&self) -> Vec<String> {
        let mut all: Vec<String> = self.edges.keys().cloned().collect();
        for e in self.edges.values() {
            if !all.contains(&e.parent) {
                all.push(e.parent.clone());
            }
        }
        all.sort();
        all
    }
}

fn pose_in_root(chain: &[&Edge], t: f64) -> Isometry3<f64> {
    chain
        .iter()
        .fold(Isometry3::identity(), |acc, e| acc * e.at(t))
}

/// Reads the bag at `path` (at most `limit` bytes) and makes one demonstration (see the module
/// doc).
pub fn read_bag_demo(
    path: &Path,
    opts: &TfDemoOptions,
    limit: u64,
) -> Result<TpDemoSet, TfDemoError> {
    let reader = BagReader::open_limited(path, limit)?;
    bag_demo(&reader, opts)
}

/// The demonstration of an opened bag (see the module doc).
pub fn bag_demo(reader: &BagReader, opts: &TfDemoOptions) -> Result<TpDemoSet, TfDemoError> {
    let path = reader.origin().to_string();
    let invalid = |msg: String| TfDemoError::Invalid {
        path: path.clone(),
        msg,
    };
    if opts.frames.is_empty() {
        return Err(invalid(
            "no frames asked for (--frames base,foot,...)".into(),
        ));
    }
    if let Some(dt) = opts.dt
        && !(dt.is_finite() && dt > 0.0)
    {
        return Err(invalid(format!(
            "dt = {dt} (expected a positive number of seconds)"
        )));
    }
    let mut edges: BTreeMap<String, Edge> = BTreeMap::new();
    let mut add = |t: f64, parent: &str, child: &str, tr: &Transform, what: String| {
        let Some(x) = iso(tr) else {
            return Err(format!(
                "{what}: transform {parent} <- {child} is not finite or its rotation is not a unit quaternion"
            ));
        };
        let e = edges.entry(child.to_string()).or_insert_with(|| Edge {
            parent: parent.to_string(),
            samples: Vec::new(),
        });
        if e.parent != parent {
            return Err(format!(
                "{what}: frame {child} has two parents, {} and {parent}",
                e.parent
            ));
        }
        e.samples.push((t, x));
        Ok(())
    };
    if reader.topic(&opts.static_topic).is_some() {
        for (k, (_, m)) in reader
            .read_all::<TFMessage>(&opts.static_topic)?
            .iter()
            .enumerate()
        {
            for tr in &m.transforms {
                add(
                    f64::NEG_INFINITY,
                    &tr.header.frame_id,
                    &tr.child_frame_id,
                    &tr.transform,
                    format!("{} message {k}", opts.static_topic),
                )
                .map_err(&invalid)?;
            }
        }
    }
    for (k, (_, m)) in reader
        .read_all::<TFMessage>(&opts.topic)?
        .iter()
        .enumerate()
    {
        for tr in &m.transforms {
            add(
                tr.header.stamp.secs(),
                &tr.header.frame_id,
                &tr.child_frame_id,
                &tr.transform,
                format!("{} message {k}", opts.topic),
            )
            .map_err(&invalid)?;
        }
    }
    for e in edges.values_mut() {
        e.samples.sort_by(|a, b| a.0.total_cmp(&b.0));
        e.samples.dedup_by(|a, b| a.0 == b.0);
        if e.samples.len() > 1 && e.samples[0].0 == f64::NEG_INFINITY {
            // A static transform also published on /tf: keep the stamped ones.
            e.samples.remove(0);
        }
    }
    let tree = Tree { edges };
    let known = || tree.known().join(", ");
    let no_frame = |role: &'static str, frame: &str| TfDemoError::NoFrame {
        path: path.clone(),
        role,
        frame: frame.to_string(),
        topic: opts.topic.clone(),
        known: known(),
    };
    let is_known =
        |f: &str| tree.edges.contains_key(f) || tree.edges.values().any(|e| e.parent == f);
    if !tree.edges.contains_key(&opts.tip) {
        return Err(no_frame("tip", &opts.tip));
    }
    let (tip_chain, tip_root) = tree.chain(&opts.tip);
    let mut frames = Vec::new();
    for spec in &opts.frames {
        let (name, at_start) = match spec.strip_suffix("@start") {
            Some(n) => (n, true),
            None => (spec.as_str(), false),
        };
        if !is_known(name) {
            return Err(no_frame("frame", name));
        }
        let (chain, root) = tree.chain(name);
        if root != tip_root {
            return Err(TfDemoError::NotConnected {
                path: path.clone(),
                frame: name.to_string(),
                frame_root: root,
                tip: opts.tip.clone(),
                tip_root: tip_root.clone(),
            });
        }
        frames.push((chain, at_start));
    }
    // The span where every chain has data.
    let mut t0 = f64::NEG_INFINITY;
    let mut t1 = f64::INFINITY;
    for e in tip_chain
        .iter()
        .chain(frames.iter().flat_map(|(c, _)| c.iter()))
    {
        let (a, b) = e.span();
        if a.is_finite() {
            t0 = t0.max(a);
            t1 = t1.min(b);
        }
    }
    let tip_times: Vec<f64> = tip_chain
        .last()
        .map(|e| {
            e.samples
                .iter()
                .map(|s| s.0)
                .filter(|t| t.is_finite())
                .collect()
        })
        .unwrap_or_default();
    if !t0.is_finite() || !t1.is_finite() || tip_times.len() < 2 || t1 <= t0 {
        return Err(invalid(format!(
            "the tip {} and the frames have no common span of stamped transforms on {} (tip samples: {})",
            opts.tip,
            opts.topic,
            tip_times.len()
        )));
    }
    let dt = match opts.dt {
        Some(d) => d,
        None => {
            let mut d: Vec<f64> = tip_times
                .windows(2)
                .map(|w| w[1] - w[0])
                .filter(|d| *d > 0.0)
                .collect();
            d.sort_by(f64::total_cmp);
            // Stamps are whole nanoseconds: so is their period.
            d.get(d.len() / 2)
                .map(|m| (m * 1e9).round() / 1e9)
                .ok_or_else(|| invalid("the tip's stamps do not advance".into()))?
        }
    };
    let nf = ((t1 - t0) / dt + 1e-9).floor() + 1.0;
    if !(2.0..=opts.max_samples as f64).contains(&nf) {
        return Err(invalid(format!(
            "{nf} samples at dt {dt} s over {:.3} s (expected 2..={})",
            t1 - t0,
            opts.max_samples
        )));
    }
    let n = nf as usize;
    let mut track = PoseTrack::default();
    let mut quats = Vec::with_capacity(n);
    let start_poses: Vec<Isometry3<f64>> =
        frames.iter().map(|(c, _)| pose_in_root(c, t0)).collect();
    for i in 0..n {
        let t = t0 + i as f64 * dt;
        let tip = pose_in_root(&tip_chain, t);
        track.t.push(t - t0);
        let p = tip.translation.vector;
        track.pos.push(vec![p.x, p.y, p.z]);
        quats.push(tip.rotation);
        track.frames.push(
            frames
                .iter()
                .zip(&start_poses)
                .map(|((c, at_start), s)| {
                    let f = if *at_start { *s } else { pose_in_root(c, t) };
                    let b = f.translation.vector;
                    FramePose::Spatial([b.x, b.y, b.z], f.rotation)
                })
                .collect(),
        );
    }
    track.quat = Some(quats);
    let (demo, features, _) = track.to_tp_demo().map_err(|e| invalid(e.to_string()))?;
    Ok(TpDemoSet {
        demos: vec![demo],
        features,
        frame_names: opts.frames.clone(),
        dt: Some(dt),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bag::{BagWriter, Qos};
    use crate::msg::{Header, TransformStamped};

    fn tf(t: f64, parent: &str, child: &str, p: [f64; 3], yaw: f64) -> TransformStamped {
        let q = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
        TransformStamped {
            header: Header::at(t, parent),
            child_frame_id: child.into(),
            transform: Transform::from(&Isometry3::from_parts(
                Translation3::new(p[0], p[1], p[2]),
                q,
            )),
        }
    }

    /// base → link1 (rotating) → tool: the tip's pose is the composition; foot is on /tf at a
    /// lower rate; a missing frame names the bag and the frame.
    #[test]
    fn composes_the_chain_and_names_missing_frames() {
        let dir = std::env::temp_dir().join(format!("tandem-tfdemo-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("d.mcap");
        let mut b = BagWriter::create(&p, true).unwrap();
        b.declare::<TFMessage>("/tf", Qos::TF).unwrap();
        for k in 0..=100u64 {
            let t = k as f64 * 0.01;
            let mut m = TFMessage {
                transforms: vec![
                    tf(t, "base", "link1", [0.0, 0.0, 0.5], t),
                    tf(t, "link1", "tool", [0.2, 0.0, 0.0], 0.0),
                ],
            };
            if k % 4 == 0 {
                m.transforms
                    .push(tf(t, "base", "foot", [0.6 + 0.1 * t, 0.0, 0.1], 0.0));
            }
            b.write("/tf", (t * 1e9) as u64, &m).unwrap();
        }
        b.finish().unwrap();
        let opts = TfDemoOptions::new(vec!["base".into(), "foot".into()], "tool");
        let set = read_bag_demo(&p, &opts, 1 << 30).unwrap();
        assert_eq!(set.frame_names, vec!["base", "foot"]);
        assert!((set.dt.unwrap() - 0.01).abs() < 1e-9);
        let d = &set.demos[0];
        assert_eq!(d.demo.len(), 101);
        // At t = 0.5: tool = base ← link1 (yaw 0.5) ← (0.2, 0, 0).
        let s = d.demo.sample(50);
        assert!((s[0] - 0.2 * 0.5f64.cos()).abs() < 1e-6, "{s:?}");
        assert!((s[1] - 0.2 * 0.5f64.sin()).abs() < 1e-6, "{s:?}");
        assert!((s[2] - 0.5).abs() < 1e-9);
        // The foot frame moves: one frame set per sample, interpolated.
        assert_eq!(d.frames.len(), 101);
        assert!((d.frames[50][1].b[0] - 0.65).abs() < 1e-6);
        // Errors name the bag and the frame.
        let e = read_bag_demo(
            &p,
            &TfDemoOptions::new(vec!["shoe".into()], "tool"),
            1 << 30,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("d.mcap") && e.contains("\"shoe\"") && e.contains("foot, link1"),
            "{e}"
        );
        let e = read_bag_demo(
            &p,
            &TfDemoOptions::new(vec!["base".into()], "ee_link"),
            1 << 30,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("tip \"ee_link\""), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
