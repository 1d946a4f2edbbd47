//! `surfmap brdf` (not written yet).

/// Arguments of `surfmap brdf`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap brdf' is not implemented yet")
}
