//! A decimated trace of an episode's continuous signals, for reports (sampled at 50 Hz).

use crate::dispatch::Primitive;
use crate::log::{LogLine, Record};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// One trace sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TraceSample {
    /// Simulated time, seconds.
    pub t: f64,
    /// End-effector position, world frame, metres.
    pub ee: [f64; 3],
    /// End-effector position in the (true) foot frame, metres.
    pub ee_in_part: [f64; 3],
    /// True foot (toe-tip) position, world frame, metres.
    pub part: [f64; 3],
    /// Whether perception saw the foot at this tick.
    pub part_seen: bool,
    /// The primitive running, if any.
    pub primitive: Option<Primitive>,
    /// The HSMM state the reference is in (index in the primitive's model), if a primitive runs.
    pub hsmm_state: Option<usize>,
    /// End-effector speed, m/s.
    pub ee_speed: f64,
    /// The speed bound in effect (near the foot: the safety bound; else the free-space bound), m/s.
    pub speed_bound: f64,
    /// Duration factor of the running primitive (speed choice), if any.
    pub duration_factor: Option<f64>,
}

/// A demonstration path for the report: positions in the foot frame of that demonstration.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DemoPaths {
    /// Per primitive, the demonstrations' end-effector positions in their foot frame, metres.
    pub in_part: BTreeMap<Primitive, Vec<Vec<[f64; 3]>>>,
}

/// The trace of one episode.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    /// Samples, in time order.
    pub samples: Vec<TraceSample>,
}

impl Trace {
    /// Sampling period, seconds.
    pub const PERIOD: f64 = 0.02;
}

/// The Graphviz DOT graph of the actions taken in an episode, built from its log: a node per
/// observed symbolic state (labelled with its true facts), an edge per action from the state it was
/// chosen in to the state observed after it, labelled with the step, action and outcome status
/// (dashed red when the outcome was not the expected one).
pub fn actions_dot(lines: &[LogLine]) -> String {
    let mut nodes: Vec<Vec<String>> = Vec::new();
    let node_of = |facts: &[String], nodes: &mut Vec<Vec<String>>| -> usize {
        match nodes.iter().position(|n| n.as_slice() == facts) {
            Some(i) => i,
            None => {
                nodes.push(facts.to_vec());
                nodes.len() - 1
            }
        }
    };
    let mut edges: Vec<(usize, usize, String, bool)> = Vec::new();
    let mut cur: Option<usize> = None;
    let mut pending: Option<(usize, String)> = None;
    for l in lines {
        match &l.record {
            Record::Observe { facts } => cur = Some(node_of(facts, &mut nodes)),
            Record::Action { step, action, .. } => {
                if let Some(c) = cur {
                    pending = Some((c, format!("{}: {}", step + 1, action)));
                }
            }
            Record::Outcome {
                observed, status, ..
            } => {
                if let Some((from, label)) = pending.take() {
                    let to = node_of(observed, &mut nodes);
                    edges.push((
                        from,
                        to,
                        format!("{label} ({status})"),
                        status == "expected",
                    ));
                    cur = Some(to);
                }
            }
            _ => {}
        }
    }
    let mut s =
        String::from("digraph episode {\n  rankdir=LR;\n  node [shape=box, fontsize=10];\n");
    for (i, n) in nodes.iter().enumerate() {
        let label = if n.is_empty() {
            "(no facts)".to_string()
        } else {
            n.join("\\n")
        };
        let _ = writeln!(s, "  s{i} [label=\"{}\"];", label.replace('"', "'"));
    }
    for (a, b, label, expected) in &edges {
        let style = if *expected {
            ""
        } else {
            ", style=dashed, color=red"
        };
        let _ = writeln!(
            s,
            "  s{a} -> s{b} [label=\"{}\"{style}];",
            label.replace('"', "'")
        );
    }
    s.push_str("}\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::Record;

    fn line(record: Record) -> LogLine {
        LogLine {
            t_sim: 0.0,
            t_wall: 0.0,
            record,
        }
    }

    #[test]
    fn dot_has_an_edge_per_action() {
        let lines = vec![
            line(Record::Observe { facts: vec![] }),
            line(Record::Action {
                step: 0,
                action: "grasp_shoe slow".into(),
                speed: Some("slow".into()),
                primitives: vec!["grasp".into()],
                predicted: vec![],
            }),
            line(Record::Outcome {
                action: "grasp_shoe slow".into(),
                observed: vec!["(shoe-grasped)".into()],
                expected: vec!["(shoe-grasped)".into()],
                status: "expected".into(),
                prob: 0.9,
                duration: 2.0,
            }),
            line(Record::Observe {
                facts: vec!["(shoe-grasped)".into()],
            }),
            line(Record::Action {
                step: 1,
                action: "approach_foot slow".into(),
                speed: Some("slow".into()),
                primitives: vec!["approach".into()],
                predicted: vec![],
            }),
            line(Record::Outcome {
                action: "approach_foot slow".into(),
                observed: vec!["(foot-away)".into(), "(shoe-grasped)".into()],
                expected: vec!["(at-foot)".into(), "(shoe-grasped)".into()],
                status: "predicted".into(),
                prob: 0.1,
                duration: 2.0,
            }),
        ];
        let d = actions_dot(&lines);
        assert_eq!(d.matches(" -> ").count(), 2);
        assert_eq!(d.matches("[label=").count(), 5);
        assert!(d.contains("style=dashed"));
        assert!(d.starts_with("digraph"));
    }
}
