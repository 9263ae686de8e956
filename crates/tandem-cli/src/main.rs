//! `tandem`: the command-line front of the tandem workspace. Thin by design: every algorithm lives in
//! a library crate; this binary parses flags, reads and writes files, draws progress and reports.

use clap::{Parser, Subcommand};

mod adapt;
mod adapt_report;
mod bag;
mod calibrate;
mod experiment;
mod files;
mod learn;
mod plan;
mod report;
mod ros;
mod run;
mod task;

/// tandem: symbolic planning joined with learned motion primitives for assistive dressing
/// (Canal, Pignat, Alenyà, Calinon, Torras, ICRA 2018).
#[derive(Parser)]
#[command(name = "tandem", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run episodes of a task (shoe fitting by default) in the simulated world (the main job).
    Run(run::RunArgs),
    /// Reproduce the paper's experiments (recovery, ask, speed).
    Experiment(experiment::ExperimentArgs),
    /// Solve a PPDDL problem and report the policy.
    Plan(plan::PlanArgs),
    /// Learn a (task-parameterized) HSMM motion primitive from demonstrations.
    Learn(learn::LearnArgs),
    /// Reproduce a learned primitive for new frames and a speed.
    Reproduce(learn::ReproduceArgs),
    /// Estimate the domain's outcome probabilities from episode logs (a calibration file).
    Calibrate(calibrate::CalibrateArgs),
    /// The executive and the simulated world as ROS 2 nodes (loopback only).
    Ros(ros::RosArgs),
    /// Inspect rosbag2 MCAP bags (`info`: topics, types, counts, duration).
    Bag(bag::BagArgs),
    /// Task packages: `new NAME` writes a commented skeleton, `check DIR` validates one.
    Task(task::TaskArgs),
}

/// Restores the default action of SIGPIPE, so that `tandem ... | head` ends quietly when the reader
/// closes the pipe (as Unix tools do) instead of panicking in `println!` on a broken pipe.
#[cfg(unix)]
fn default_sigpipe() {
    const SIGPIPE: i32 = 13;
    const SIG_DFL: usize = 0;
    unsafe extern "C" {
        fn signal(signum: i32, handler: usize) -> usize;
    }
    // SAFETY: `signal` from the C library, called once at start-up before any thread exists, with the
    // default disposition; it has no other effect on the program's memory.
    unsafe {
        signal(SIGPIPE, SIG_DFL);
    }
}

#[cfg(not(unix))]
fn default_sigpipe() {}

fn main() -> std::process::ExitCode {
    default_sigpipe();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("TANDEM_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(a) => run::main(a),
        Command::Experiment(a) => experiment::main(a),
        Command::Plan(a) => plan::main(a),
        Command::Learn(a) => learn::main(a),
        Command::Reproduce(a) => learn::reproduce(a),
        Command::Calibrate(a) => calibrate::main(a),
        Command::Ros(a) => ros::main(a),
        Command::Bag(a) => bag::main(a),
        Command::Task(a) => task::main(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}
