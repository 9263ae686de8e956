//! tandem-exec: the two-level executive (under construction).
#![warn(missing_docs)]

pub mod abstraction;
pub mod dispatch;
pub mod log;
pub mod monitor;
pub mod outcome;
pub mod user;
pub mod symbolic;
pub mod stats;
pub mod trace;
pub mod narrate;
pub mod speech;
