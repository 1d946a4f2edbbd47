//! `surfmap robot ik` (not written yet).

/// Arguments of `surfmap robot ik`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap robot ik' is not implemented yet")
}
