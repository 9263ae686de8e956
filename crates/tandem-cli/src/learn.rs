//! `tandem learn` and `tandem reproduce` (being built).

/// Flags of `tandem learn`.
#[derive(clap::Args)]
pub struct LearnArgs {}

/// Flags of `tandem reproduce`.
#[derive(clap::Args)]
pub struct ReproduceArgs {}

/// Entry point of `tandem learn`.
pub fn main(_args: LearnArgs) -> anyhow::Result<std::process::ExitCode> {
    anyhow::bail!("`tandem learn` is not built yet")
}

/// Entry point of `tandem reproduce`.
pub fn reproduce(_args: ReproduceArgs) -> anyhow::Result<std::process::ExitCode> {
    anyhow::bail!("`tandem reproduce` is not built yet")
}
