//! `surfmap roughness` (not written yet).

/// Arguments of `surfmap roughness`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("'surfmap roughness' is not implemented yet")
}
