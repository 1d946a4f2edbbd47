//! `surfmap plan` (not written yet).

/// Arguments of `surfmap plan`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap plan' is not implemented yet")
}
