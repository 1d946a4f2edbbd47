//! `surfmap simulate stack` (not written yet).

/// Arguments of `surfmap simulate stack`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap simulate stack' is not implemented yet")
}
