//! `surfmap features` (not written yet).

/// Arguments of `surfmap features`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap features' is not implemented yet")
}
