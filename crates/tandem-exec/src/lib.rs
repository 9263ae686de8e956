//! # tandem-exec
//!
//! The two-level executive of tandem (after Canal, Pignat, Alenyà, Calinon, Torras, "Joining
//! high-level symbolic planning with low-level motion primitives in adaptive HRI: application to
//! dressing assistance", ICRA 2018): the only place where the symbolic planner and the learned
//! motion primitives meet.
//!
//! The task is data: a task package ([`task`]: `task.toml`, the PPDDL domain and its problems; the
//! shoe-fitting package `tasks/shoe/` is embedded) says what the frames, signals, predicates,
//! actions and monitors are.
//!
//! Loop ([`executive::run_episode`]): observe the world -> abstract the package's signals into its
//! predicates with hysteresis ([`abstraction`]) -> a grounded state ([`symbolic`]) -> the policy's
//! best action ([`planner`], `tandem-mdp`) -> dispatch it through the package's per-action table
//! ([`dispatch`]): a motion runs its learned TP-HSMM primitives ([`skills`]) at the chosen speed,
//! tracked by the receding-horizon LQT and executed by operational-space control behind a speed
//! limiter, watched by the monitors ([`monitor`]) in the simulated world ([`body`]); `inform` and
//! the asks are utterances ([`speech`]) -> compare the observed outcome with the planner's
//! prediction ([`outcome`]) -> replan when it is not the expected one. Everything is written to a
//! JSON Lines episode log ([`log`]) that narration ([`narrate`]) and reports ([`trace`]) read.
//! [`system`] puts one episode together; [`experiments`] reproduces the paper's three experiments
//! on top of [`stats`]. [`belief`] learns the user's preferences from their reactions (a posterior
//! over the six profiles that the planner acts on, kept between visits), and [`adapt`] measures it.
//!
//! ```no_run
//! use tandem_exec::system::{LibraryOptions, PrimitiveLibrary, Scenario, run_scenario};
//! let (lib, _) = PrimitiveLibrary::load_or_learn(&LibraryOptions::default()).unwrap();
//! let out = run_scenario(&lib, &Scenario::default(), 1, None).unwrap();
//! println!("fitted: {}", out.summary.fitted);
//! ```
#![warn(missing_docs)]

pub mod abstraction;
pub mod adapt;
pub mod belief;
pub mod body;
pub mod calibrate;
pub mod dispatch;
pub mod executive;
pub mod experiments;
pub mod log;
pub mod lowlevel;
pub mod monitor;
pub mod narrate;
pub mod outcome;
pub mod planner;
pub mod reactions;
pub mod robot;
pub mod skills;
pub mod speech;
pub mod stats;
pub mod symbolic;
pub mod system;
pub mod task;
pub mod trace;
pub mod user;
