//! `surfmap experiment` (not written yet).

/// Arguments of `surfmap experiment`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap experiment' is not implemented yet")
}
