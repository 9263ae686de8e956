//! The embedded shoe-fitting domain and the planner the executive consults.
//!
//! The domain (`domains/shoe-fitting/domain.ppddl`) and its six user-profile problems are compiled
//! into the binary (`include_str!`), so the executive needs no files. The user model picks the
//! problem (`<speed>-<verbosity>.ppddl`), the text is parsed and grounded by `tandem-ppddl`, and
//! the task is solved by `tandem-mdp` (value iteration over the reachable states, reward criterion:
//! the shoe domain is small, so every state the executive can observe is answered by a lookup, and a
//! state never reached from the initial state is solved on demand, reusing the values already known).

use crate::user::{Speed, UserModel};
use tandem_mdp::{PlanConfig, Policy, SolverKind};
use tandem_ppddl::Task;

/// The shoe-fitting domain, embedded.
pub const DOMAIN: &str = include_str!("../../../domains/shoe-fitting/domain.ppddl");

/// The problem text for a user model (embedded).
pub fn problem_text(m: UserModel) -> &'static str {
    match (m.speed, m.informative) {
        (Speed::Slow, true) => {
            include_str!("../../../domains/shoe-fitting/problems/slow-informative.ppddl")
        }
        (Speed::Slow, false) => {
            include_str!("../../../domains/shoe-fitting/problems/slow-non-informative.ppddl")
        }
        (Speed::Medium, true) => {
            include_str!("../../../domains/shoe-fitting/problems/medium-informative.ppddl")
        }
        (Speed::Medium, false) => {
            include_str!("../../../domains/shoe-fitting/problems/medium-non-informative.ppddl")
        }
        (Speed::Quick, true) => {
            include_str!("../../../domains/shoe-fitting/problems/quick-informative.ppddl")
        }
        (Speed::Quick, false) => {
            include_str!("../../../domains/shoe-fitting/problems/quick-non-informative.ppddl")
        }
    }
}

/// Errors building the planner.
#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    /// The domain or problem text did not load (parse or grounding diagnostic).
    #[error("shoe domain ({problem}): {source}")]
    Load {
        /// The problem file.
        problem: String,
        /// The diagnostic.
        source: tandem_ppddl::LoadError,
    },
    /// The solver failed.
    #[error("solving the shoe domain: {0}")]
    Solve(#[from] tandem_mdp::MdpError),
    /// The task lacks a fact of the contract.
    #[error(transparent)]
    Missing(#[from] crate::symbolic::MissingFact),
}

/// Grounds the embedded domain with the problem of `m`.
pub fn load_task(m: UserModel) -> Result<Task, PlannerError> {
    load_task_from(
        DOMAIN,
        problem_text(m),
        &format!("{}-{}.ppddl", m.speed, m.verbosity_name()),
    )
}

/// Grounds a domain text with a problem text (`file` names the problem in diagnostics).
pub fn load_task_from(domain: &str, problem: &str, file: &str) -> Result<Task, PlannerError> {
    let text = format!("{domain}\n{problem}");
    tandem_ppddl::load_str(&text, file, None).map_err(|source| PlannerError::Load {
        problem: file.to_string(),
        source,
    })
}

/// Solves the task for `m` (value iteration, reward criterion, lexicographic dead ends).
pub fn solve(m: UserModel) -> Result<Policy, PlannerError> {
    solve_task(load_task(m)?)
}

/// Solves a grounded shoe task (e.g. one with calibrated probabilities,
/// [`crate::calibrate::calibrated_task`]) as [`solve`] does.
pub fn solve_task(task: Task) -> Result<Policy, PlannerError> {
    let cfg = PlanConfig {
        solver: SolverKind::Vi,
        ..PlanConfig::default()
    };
    Ok(Policy::solve(task, cfg)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_profile_loads_and_solves() {
        for m in UserModel::all() {
            let mut p = solve(m).unwrap();
            let init = p.task().init.clone();
            let a = p
                .best_action(&init)
                .expect("an action from the initial state");
            let name = p.task().actions[a].name.clone();
            assert!(crate::dispatch::dispatch(&name).is_ok(), "{name}");
            crate::symbolic::FactMap::new(p.task()).unwrap();
        }
    }
}
