//! `tandem plan` (being built).

/// Flags of `tandem plan`.
#[derive(clap::Args)]
pub struct PlanArgs {}

/// Entry point of `tandem plan`.
pub fn main(_args: PlanArgs) -> anyhow::Result<std::process::ExitCode> {
    anyhow::bail!("`tandem plan` is not built yet")
}
