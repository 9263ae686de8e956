//! Policy output: JSON (serde) and Graphviz DOT of the states reachable under the policy, written
//! atomically (no temporary file left behind).

use tandem_mdp::export::{policy_dot, policy_json};
use tandem_mdp::tireworld::triangle_tireworld;
use tandem_mdp::{Criterion, PlanConfig, Policy, SolverKind};

#[test]
fn policy_json_and_dot_describe_the_policy_graph() {
    let task = tandem_ppddl::load_str(&triangle_tireworld(1), "p01.pddl", None).unwrap();
    let mut p = Policy::solve(
        task,
        PlanConfig {
            solver: SolverKind::Vi,
            criterion: Criterion::Cost,
            ..PlanConfig::default()
        },
    )
    .unwrap();
    let js = policy_json(&mut p).unwrap();
    assert_eq!(js.solver, "vi");
    assert_eq!(js.states[0].id, p.init_id());
    assert_eq!(js.states[0].action.as_deref(), Some("move-car l-1-1 l-2-1"));
    assert!((js.states[0].value.unwrap() - 6.25).abs() < 1e-9);
    assert!(js.states.iter().any(|s| s.goal && s.action.is_none()));
    let dot = policy_dot(&mut p).unwrap();
    assert!(dot.starts_with("digraph policy {"));
    assert!(dot.contains("move-car l-1-1 l-2-1\\np=0.5000"));
    assert_eq!(dot.matches(" -> ").count(), {
        // one edge per transition of the chosen actions
        js.states
            .iter()
            .filter_map(|s| s.action.as_ref().map(|_| s.id))
            .map(|id| {
                let a = p.entry(id).and_then(|e| e.0).unwrap();
                p.store().transitions_of(id, a).unwrap().len()
            })
            .sum::<usize>()
    });

    let text = serde_json::to_string_pretty(&js).unwrap();
    let back: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(back["states"].as_array().unwrap().len(), js.states.len());
}
