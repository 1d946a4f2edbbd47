//! `surfmap simulate sweep` (not written yet).

/// Arguments of `surfmap simulate sweep`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap simulate sweep' is not implemented yet")
}
