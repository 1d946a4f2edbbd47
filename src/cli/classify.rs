//! `surfmap classify` (not written yet).

/// Arguments of `surfmap classify`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap classify' is not implemented yet")
}
