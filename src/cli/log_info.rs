//! `surfmap log info` (not written yet).

/// Arguments of `surfmap log info`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap log info' is not implemented yet")
}
