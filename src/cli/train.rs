//! `surfmap train` (not written yet).

/// Arguments of `surfmap train`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap train' is not implemented yet")
}
