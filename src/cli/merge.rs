//! `surfmap merge MAP MAP ... --out MAP`: combine maps of several runs (or tiles) of the same
//! structure exactly as if all their frames had been fused into one map; optionally drop a run
//! or single frames first (`--drop-log`, `--drop-frame`).

use std::path::PathBuf;

use anyhow::{bail, Context};
use surfmap::map::{FrameId, SurfelMap};

/// Arguments of `surfmap merge`.
#[derive(clap::Args)]
pub struct Args {
    /// Maps to merge (one is allowed, e.g. with --drop-log).
    #[arg(required = true)]
    maps: Vec<PathBuf>,
    /// The merged map (written in map file format version 3; version-1 and version-2 inputs are
    /// upgraded).
    #[arg(long)]
    out: PathBuf,
    /// Remove every frame of this run: its name, the `--run-name` of `surfmap fuse` (default the
    /// log's file name, e.g. sweep.mcap; `run` in fuse's --stats JSON, listed in `surfmap report`).
    #[arg(long = "drop-log", value_name = "SOURCE")]
    drop_log: Vec<String>,
    /// Remove one frame, given as SOURCE@STAMP_NS (the run's name and the frame's colour-image
    /// stamp in nanoseconds, `stamp_ns` of fuse's --stats JSON).
    #[arg(long = "drop-frame", value_name = "SOURCE@STAMP_NS")]
    drop_frame: Vec<String>,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    // --out may be one of the maps: the merge reads them all before it replaces that one whole.
    super::outputs::check_folders(&[("--out", Some(&args.out))])?;
    let mut merged: Option<SurfelMap> = None;
    for path in &args.maps {
        let m = SurfelMap::read(path)?;
        match merged.as_mut() {
            None => merged = Some(m),
            Some(into) => {
                if let Some(why) = into.incompatibility(&m) {
                    bail!(
                        "{}: cannot merge with {}: {why}",
                        path.display(),
                        args.maps[0].display()
                    );
                }
                into.absorb(m)
                    .with_context(|| format!("{}", path.display()))?;
            }
        }
    }
    let mut map = merged.expect("clap requires one map");
    for source in &args.drop_log {
        let n = map.remove_source(source);
        if n == 0 {
            bail!("--drop-log {source}: no frame of that run is in the maps");
        }
        println!("dropped {n} frames of run {source}");
    }
    for spec in &args.drop_frame {
        let (source, stamp) = spec
            .rsplit_once('@')
            .with_context(|| format!("--drop-frame {spec}: expected SOURCE@STAMP_NS"))?;
        let stamp: i64 = stamp
            .parse()
            .with_context(|| format!("--drop-frame {spec}: the stamp is not an integer"))?;
        map.remove_frame(&FrameId::new(source, stamp))?;
        println!("dropped frame {spec}");
    }
    map.write(&args.out)?;
    let s = map.summary();
    println!(
        "{}: {} frames, {} surfels, observed area {:.3} m², mean entropy {:.3} nats",
        args.out.display(),
        s.frames,
        s.surfels,
        s.observed_area_m2,
        s.mean_entropy_nats
    );
    Ok(())
}
