//! Output: the policy as JSON and the policy graph as Graphviz DOT (the CLI writes them with its
//! one file writer, `tandem_motion::io::write_file`).

use std::fmt::Write as _;

use serde::Serialize;

use crate::error::MdpError;
use crate::policy::Policy;

/// One state of the exported policy.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PolicyEntry {
    /// Dense state id (0 is the initial state).
    pub id: u32,
    /// True fluent facts.
    pub facts: Vec<String>,
    /// Whether the state is a goal.
    pub goal: bool,
    /// Chosen ground action (None: goal, dead end or give up).
    pub action: Option<String>,
    /// Value in criterion units (None where infinite: the goal is unreachable).
    pub value: Option<f64>,
    /// Goal probability from this state.
    pub goal_probability: f64,
}

/// The exported policy: every state reachable from the initial state under the policy.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PolicyJson {
    /// Domain name.
    pub domain: String,
    /// Problem name.
    pub problem: String,
    /// Solver name.
    pub solver: String,
    /// Criterion name.
    pub criterion: String,
    /// The states.
    pub states: Vec<PolicyEntry>,
}

/// Collects the policy graph of `p` as [`PolicyJson`].
pub fn policy_json(p: &mut Policy) -> Result<PolicyJson, MdpError> {
    let ids = p.policy_states()?;
    let obj = *p.objective();
    let mut states = Vec::with_capacity(ids.len());
    for &id in &ids {
        let st = p.store().state(id);
        let facts = st
            .true_facts()
            .map(|f| p.task().facts[f as usize].clone())
            .collect();
        let (act, v, prob) = p.entry(id).unwrap_or((None, f64::INFINITY, 0.0));
        let goal = p.store().is_goal(id);
        let (v, prob) = if goal {
            (obj.goal_value, 1.0)
        } else {
            (v, prob)
        };
        states.push(PolicyEntry {
            id,
            facts,
            goal,
            action: act.map(|a| p.task().actions[a].name.clone()),
            value: v.is_finite().then(|| obj.report(v)),
            goal_probability: prob,
        });
    }
    Ok(PolicyJson {
        domain: p.task().domain.clone(),
        problem: p.task().problem.clone(),
        solver: p.config().solver.name().to_string(),
        criterion: obj.criterion.name().to_string(),
        states,
    })
}

fn esc(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"")
}

/// The policy graph as Graphviz DOT: states reachable under the policy (label: true facts; goals
/// double-circled, states without action in red), edges labelled with action and probability.
pub fn policy_dot(p: &mut Policy) -> Result<String, MdpError> {
    let ids = p.policy_states()?;
    let mut out = String::new();
    let _ = writeln!(out, "digraph policy {{");
    let _ = writeln!(
        out,
        "  rankdir=LR; node [shape=box, fontsize=10]; edge [fontsize=9];"
    );
    for &id in &ids {
        let st = p.store().state(id);
        let facts: Vec<&str> = st
            .true_facts()
            .map(|f| p.task().facts[f as usize].as_str())
            .collect();
        let label = if facts.is_empty() {
            "(empty)".to_string()
        } else {
            facts.join("\\n")
        };
        let goal = p.store().is_goal(id);
        let act = p.entry(id).and_then(|e| e.0);
        let style = if goal {
            ", shape=doubleoctagon, color=darkgreen"
        } else if act.is_none() {
            ", color=red"
        } else if id == p.init_id() {
            ", penwidth=2"
        } else {
            ""
        };
        let _ = writeln!(
            out,
            "  s{id} [label=\"s{id}\\n{}\"{style}];",
            esc(&label).replace("\\\\n", "\\n")
        );
    }
    for &id in &ids {
        let Some(a) = p.entry(id).and_then(|e| e.0) else {
            continue;
        };
        let name = esc(&p.task().actions[a].name);
        for t in p.store().transitions_of(id, a).unwrap_or_default() {
            let _ = writeln!(
                out,
                "  s{id} -> s{} [label=\"{name}\\np={:.4}\"];",
                t.next, t.prob
            );
        }
    }
    let _ = writeln!(out, "}}");
    Ok(out)
}
