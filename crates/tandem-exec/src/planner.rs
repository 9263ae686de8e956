//! The embedded shoe-fitting domain and the planner the executive consults.
//!
//! The shoe package's domain (`tasks/shoe/domain.ppddl`) and its six user-profile problems are
//! compiled into the binary (`include_str!`, [`crate::task::TaskPackage::embedded`]), so the executive
//! needs no files; another package's come from its folder ([`solve_package`]). The user model picks the
//! problem (`<speed>-<verbosity>.ppddl`), the text is parsed and grounded by `tandem-ppddl`, and
//! the task is solved by `tandem-mdp` (value iteration over the reachable states, reward criterion:
//! the shoe domain is small, so every state the executive can observe is answered by a lookup, and a
//! state never reached from the initial state is solved on demand, reusing the values already known).

use crate::task::TaskPackage;
use crate::user::UserModel;
use tandem_mdp::{PlanConfig, Policy, SolverKind};
use tandem_ppddl::Task;

/// The default embedded package's domain text.
pub fn domain_text() -> &'static str {
    crate::task::embedded_file("domain.ppddl").unwrap_or("")
}

/// The default embedded package's problem text for a user model.
pub fn problem_text(m: UserModel) -> &'static str {
    crate::task::embedded_file(&format!(
        "problems/{}",
        crate::task::profile_key(m) + ".ppddl"
    ))
    .unwrap_or("")
}

/// Errors building the planner.
#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    /// The domain or problem text did not load (parse or grounding diagnostic).
    #[error("domain ({problem}): {source}")]
    Load {
        /// The problem file.
        problem: String,
        /// The diagnostic.
        source: tandem_ppddl::LoadError,
    },
    /// The solver failed.
    #[error("solving the domain: {0}")]
    Solve(#[from] tandem_mdp::MdpError),
    /// The task lacks a fact of the contract.
    #[error(transparent)]
    Missing(#[from] crate::symbolic::MissingFact),
}

/// Grounds the embedded domain with the problem of `m`.
pub fn load_task(m: UserModel) -> Result<Task, PlannerError> {
    load_task_from(
        domain_text(),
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

/// Solves the shoe task for `m` (value iteration, reward criterion, lexicographic dead ends).
pub fn solve(m: UserModel) -> Result<Policy, PlannerError> {
    solve_task(load_task(m)?)
}

/// Grounds the domain of `pkg` with its problem for `m`.
pub fn load_package_task(pkg: &TaskPackage, m: UserModel) -> Result<Task, PlannerError> {
    let (file, text) = pkg.problem(m);
    load_task_from(&pkg.domain, text, &format!("{}/{file}", pkg.origin))
}

/// Solves the task of `pkg` for `m` as [`solve`] does.
pub fn solve_package(pkg: &TaskPackage, m: UserModel) -> Result<Policy, PlannerError> {
    solve_task(load_package_task(pkg, m)?)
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
            let pkg = TaskPackage::embedded();
            assert!(pkg.action_of(&name).is_some(), "{name}");
            pkg.bind(p.task()).unwrap();
        }
    }
}
