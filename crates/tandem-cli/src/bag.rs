//! `tandem bag info FILE`: what a rosbag2 MCAP bag holds (as `tandem run --bag` and the ROS node
//! record them, or any rosbag2 MCAP file): its profile, whether it is indexed, the message count,
//! the time span, and per topic its ROS type and message count. The reading is
//! `tandem_ros::bag::BagReader`'s; this file only formats.
//!
//! Exit codes as every command (`files.rs`): 0 read; 2 a file that is missing, not an MCAP
//! file, damaged (the error names the file and what is wrong; for a file without summary the
//! topics before the damage are listed first) or above `--max-input-bytes`.

use crate::files;
use anyhow::Result;
use std::path::PathBuf;
use std::process::ExitCode;
use tandem_ros::bag::{BagReader, DEFAULT_MAX_BAG_BYTES};

/// Flags of `tandem bag`.
#[derive(clap::Args)]
pub struct BagArgs {
    #[command(subcommand)]
    command: BagCommand,
}

#[derive(clap::Subcommand)]
enum BagCommand {
    /// Topics, types, message counts and duration of a bag.
    Info {
        /// The bag (`.mcap`).
        file: PathBuf,
        /// Largest bag read, in bytes (the bag is read whole).
        #[arg(long, default_value_t = DEFAULT_MAX_BAG_BYTES)]
        max_input_bytes: u64,
    },
}

/// The report of `tandem bag info`.
pub fn info(r: &BagReader) -> String {
    let secs = |ns: u64| ns as f64 * 1e-9;
    let mut s = format!(
        "{}: profile {}, {}, {} messages",
        r.origin(),
        if r.profile().is_empty() {
            "(none)"
        } else {
            r.profile()
        },
        if r.is_indexed() {
            "indexed"
        } else {
            "no summary (unfinished; scanned)"
        },
        r.message_count()
    );
    if let Some((a, b)) = r.span_ns() {
        s += &format!(
            ", {:.3} s from {:.3} s to {:.3} s",
            secs(b - a),
            secs(a),
            secs(b)
        );
    }
    s.push('\n');
    let w = r
        .topics()
        .iter()
        .map(|t| t.name.len())
        .chain([5])
        .max()
        .unwrap_or(5);
    let wt = r
        .topics()
        .iter()
        .map(|t| t.type_name.len())
        .chain([4])
        .max()
        .unwrap_or(4);
    s += &format!("{:<w$}  {:<wt$}  {:>8}\n", "topic", "type", "messages");
    for t in r.topics() {
        s += &format!("{:<w$}  {:<wt$}  {:>8}\n", t.name, t.type_name, t.count);
    }
    s
}

/// Runs `tandem bag`.
pub fn main(args: BagArgs) -> Result<ExitCode> {
    match args.command {
        BagCommand::Info {
            file,
            max_input_bytes,
        } => {
            let r = BagReader::open_limited(&file, max_input_bytes).map_err(|e| {
                if matches!(e, tandem_ros::bag::BagError::TooLarge { .. }) {
                    anyhow::anyhow!("{e}; raise it with --max-input-bytes N")
                } else {
                    anyhow::Error::new(e)
                }
            })?;
            files::out(&info(&r))?;
            match r.damage() {
                // What could be read is listed; the damage makes it an error all the same.
                Some(d) => anyhow::bail!("{}: {d}", r.origin()),
                None => Ok(ExitCode::SUCCESS),
            }
        }
    }
}
