//! `surfmap export` (not written yet).

/// Arguments of `surfmap export`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap export' is not implemented yet")
}
