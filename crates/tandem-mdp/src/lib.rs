//! tandem-mdp: solvers for the grounded probabilistic planning tasks of `tandem-ppddl`, the high
//! level of tandem (Canal et al., ICRA 2018).
//!
//! A [`tandem_ppddl::Task`] is an MDP given implicitly (bitset states, ground actions with
//! probabilistic outcomes and rewards). This crate turns it into a [`Policy`]:
//!
//! - [`StateStore`]: states interned to dense [`StateId`]s, successor lists cached per (state, action)
//!   (actions that change nothing and pay nothing left out), shared by every solver;
//! - [`Objective`]: the `reward` or `cost` [`Criterion`] and the dead-end model [`DeadEnds`]
//!   (lexicographic MaxProb-then-criterion by default, or a fixed penalty);
//! - solvers behind one [`Solver`] trait: [`ValueIteration`] (exact reference), [`Lrtdp`] (Labeled
//!   RTDP guided by h_max, then h_max and a probabilistic pattern database ([`pdb`], the default),
//!   or LM-cut: [`HeuristicKind`]; when
//!   the goal cannot be reached surely, an LAO*-style envelope search for MaxProb and the
//!   conditioned criterion) and
//!   [`Replanner`] (FF-Replan baseline);
//! - [`brtdp`]: anytime planning with bounds (Bounded RTDP, McMahan et al. ICML 2005): a lower
//!   and an upper bound on the optimal value at the start, returned when a limit stops the solve;
//!   the upper bound in the lexicographic model from closed policies, among them the RFF-style
//!   closure of determinised plans ([`rff`], Teichteil-Königsbuch et al. AAMAS 2010);
//! - [`discount`]: the reward criterion with a discount factor (for tasks whose total reward is
//!   unbounded), with the undiscounted goal probability and reward of its policy;
//! - [`evaluate`] (exact goal probability, expected reward/cost/steps of any closed-loop
//!   [`Controller`], including the replanner) and [`simulate`] (seeded Monte Carlo);
//! - [`export`]: the policy as JSON and its graph as Graphviz DOT (written without ever replacing
//!   a device or a symbolic link);
//! - [`limits`]: the states, memory, seconds, trials and sweeps one call may use, checked as they
//!   are spent; an iteration stopped short of its tolerance is [`MdpError::Limit`] with its
//!   residual, never a value;
//! - [`tireworld::triangle_tireworld`]: a generator of the IPPC 2008 triangle-tireworld family.
//!
//! ```
//! use tandem_mdp::{Policy, PlanConfig, SolverKind, Criterion};
//! # fn demo(task: tandem_ppddl::Task) -> Result<(), tandem_mdp::MdpError> {
//! let mut policy = Policy::solve(task, PlanConfig { solver: SolverKind::Lrtdp,
//!     criterion: Criterion::Reward, ..PlanConfig::default() })?;
//! let s = policy.task().init.clone();
//! let a = policy.best_action(&s);              // replans from unknown states
//! let eval = policy.evaluate()?;               // exact goal probability, expected steps
//! # let _ = (a, eval); Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod brtdp;
pub mod discount;
pub mod error;
pub mod eval;
pub mod export;
pub mod heuristic;
pub mod limits;
pub mod lmcut;
pub mod lrtdp;
pub mod objective;
pub mod pdb;
pub mod policy;
pub mod replan;
pub mod rff;
pub mod solver;
pub mod store;
#[cfg(test)]
mod testutil;
pub mod tireworld;
pub mod values;
pub mod vi;

pub use brtdp::{BoundedSolution, BrtdpConfig, solve_bounded};
pub use discount::{DiscountConfig, DiscountedSolution, solve_discounted};
pub use error::MdpError;
pub use eval::{Controller, Evaluation, PolicyController, Simulation, evaluate, simulate};
pub use heuristic::HeuristicKind;
pub use limits::{Limit, Limits};
pub use lrtdp::Lrtdp;
pub use objective::{Criterion, DeadEnds, Objective};
pub use policy::{PlanConfig, Policy, SolverKind};
pub use replan::{Plan, Replanner};
pub use solver::{SolveStats, Solver};
pub use store::{StateId, StateStore, Transition};
pub use values::Values;
pub use vi::ValueIteration;
