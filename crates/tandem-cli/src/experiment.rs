//! `tandem experiment` (being built).

/// Flags of `tandem experiment`.
#[derive(clap::Args)]
pub struct ExperimentArgs {}

/// Entry point of `tandem experiment`.
pub fn main(_args: ExperimentArgs) -> anyhow::Result<std::process::ExitCode> {
    anyhow::bail!("`tandem experiment` is not built yet")
}
