//! `surfmap fuse` (not written yet).

/// Arguments of `surfmap fuse`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap fuse' is not implemented yet")
}
