//! `surfmap simulate inspect` (not written yet).

/// Arguments of `surfmap simulate inspect`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap simulate inspect' is not implemented yet")
}
