//! tandem-exec: the two-level executive (under construction).
#![warn(missing_docs)]

pub mod abstraction;
pub mod body;
pub mod dispatch;
pub mod executive;
pub mod experiments;
pub mod log;
pub mod monitor;
pub mod narrate;
pub mod outcome;
pub mod planner;
pub mod skills;
pub mod speech;
pub mod stats;
pub mod symbolic;
pub mod system;
pub mod trace;
pub mod user;
