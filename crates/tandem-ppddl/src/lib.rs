//! tandem-ppddl: PPDDL 1.0 (Younes & Littman, CMU-CS-04-167) text to an AST with source spans, and
//! grounding into a compact [`Task`] (under construction: the task types are in place).

pub mod task;

pub use task::{Condition, Effect, GroundAction, Metric, Outcome, State, Task};
