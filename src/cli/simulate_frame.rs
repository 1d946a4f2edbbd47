//! `surfmap simulate frame` (not written yet).

/// Arguments of `surfmap simulate frame`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap simulate frame' is not implemented yet")
}
