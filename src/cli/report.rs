//! `surfmap report` (not written yet).

/// Arguments of `surfmap report`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap report' is not implemented yet")
}
