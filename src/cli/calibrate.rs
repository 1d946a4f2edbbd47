//! `surfmap calibrate` (not written yet).

/// Arguments of `surfmap calibrate`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap calibrate' is not implemented yet")
}
