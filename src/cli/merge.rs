//! `surfmap merge` (not written yet).

/// Arguments of `surfmap merge`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap merge' is not implemented yet")
}
