//! `surfmap demo` (not written yet).

/// Arguments of `surfmap demo`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap demo' is not implemented yet")
}
