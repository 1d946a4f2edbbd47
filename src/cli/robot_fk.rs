//! `surfmap robot fk` (not written yet).

/// Arguments of `surfmap robot fk`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap robot fk' is not implemented yet")
}
