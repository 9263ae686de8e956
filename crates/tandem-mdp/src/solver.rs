//! The [`Solver`] trait that all planners implement, and its statistics.

use serde::Serialize;
use tandem_ppddl::Task;

use crate::error::MdpError;
use crate::objective::Objective;
use crate::store::{StateId, StateStore};
use crate::values::Values;

/// What one `solve` call did.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct SolveStats {
    /// States expanded in the store after the call (cumulative over calls sharing the store).
    pub states_expanded: usize,
    /// States newly solved by this call.
    pub states_solved: usize,
    /// Sweeps (value iteration), trials (LRTDP) or searches (replanner) done.
    pub iterations: usize,
    /// Set when the solver handed part of the job to another method, and why.
    pub fallback: Option<String>,
    /// LRTDP with [`crate::HeuristicKind::Pdb`]: the pattern database, once built.
    pub pattern_database: Option<PdbStats>,
}

/// The size of a pattern database ([`crate::pdb::Pdb`]).
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq, Eq)]
pub struct PdbStats {
    /// Facts in the pattern.
    pub facts: usize,
    /// Abstract states reachable in the projection.
    pub abstract_states: usize,
}

/// A planner: solves the task from a state, filling its [`Values`] for (at least) every state its
/// policy can reach from there. Solving again from another state reuses what is already solved.
pub trait Solver {
    /// Short name (`vi`, `lrtdp`, `replan`).
    fn name(&self) -> &'static str;
    /// The objective being optimised.
    fn objective(&self) -> &Objective;
    /// Solves from `from`; afterwards `values().action(s)` answers every state the policy can
    /// reach from `from`.
    fn solve(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        from: StateId,
    ) -> Result<SolveStats, MdpError>;
    /// The value table.
    fn values(&self) -> &Values;
}
