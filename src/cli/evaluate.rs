//! `surfmap evaluate` (not written yet).

/// Arguments of `surfmap evaluate`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap evaluate' is not implemented yet")
}
