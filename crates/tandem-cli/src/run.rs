//! `tandem run` (being built).

/// Flags of `tandem run`.
#[derive(clap::Args)]
pub struct RunArgs {}

/// Entry point of `tandem run`.
pub fn main(_args: RunArgs) -> anyhow::Result<std::process::ExitCode> {
    anyhow::bail!("`tandem run` is not built yet")
}
