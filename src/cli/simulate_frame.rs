//! `surfmap simulate frame`: render one frame folder (rgb.png, depth.png, camera.json,
//! labels.png) and its truth.json from a scene under `maps/`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use nalgebra::{Point3, Vector3};
use surfmap::frame::LensDistortion;
use surfmap::sim::{
    self, render::RenderOptions, scene::Scene, truth::FrameTruth, MaterialOverride,
};
use surfmap::{CameraIntrinsics, LightSource};

/// Arguments of `surfmap simulate frame` (boxed: the options are many and the command enum small).
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    inner: Box<FrameArgs>,
}

/// The options of `surfmap simulate frame`.
#[derive(clap::Args)]
pub struct FrameArgs {
    /// Scene description (JSON, see maps/README.md).
    #[arg(long)]
    pub scene: PathBuf,
    /// Output frame folder (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Camera distance from the scene's view target, millimetres.
    #[arg(long, default_value_t = 500.0, conflicts_with = "camera_position")]
    pub distance_mm: f64,
    /// Incidence of the optical axis on the target's surface normal, degrees.
    #[arg(long, default_value_t = 0.0, conflicts_with = "camera_position")]
    pub tilt_deg: f64,
    /// Explicit camera position x,y,z in the scene frame, metres (with --look-at).
    #[arg(long, value_parser = parse_triple, allow_hyphen_values = true)]
    pub camera_position: Option<[f64; 3]>,
    /// Point x,y,z to look at, metres (default: the scene's view target).
    #[arg(long, value_parser = parse_triple, allow_hyphen_values = true, requires = "camera_position")]
    pub look_at: Option<[f64; 3]>,
    /// Light position x,y,z in the camera optical frame, millimetres.
    #[arg(long, value_parser = parse_triple, allow_hyphen_values = true, default_value = "60,-40,0")]
    pub light_mm: [f64; 3],
    /// Seed of the sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Render without colour noise, depth noise or depth holes.
    #[arg(long)]
    pub no_noise: bool,
    /// Image width, pixels.
    #[arg(long, default_value_t = 640)]
    pub width: u32,
    /// Image height, pixels.
    #[arg(long, default_value_t = 480)]
    pub height: u32,
    /// Focal length, pixels (principal point at the centre).
    #[arg(long, default_value_t = 525.0)]
    pub focal_px: f64,
    /// Lens distortion of the camera, `K1,K2,P1,P2,K3` (ROS plumb_bob) or eight values
    /// K1,K2,P1,P2,K3,K4,K5,K6 (rational_polynomial): the frames are rendered through it and
    /// it is recorded with them (default: a pinhole camera).
    #[arg(long, allow_hyphen_values = true)]
    pub distortion: Option<LensDistortion>,
    /// Exposure, DN·m² (pixel value of a white Lambertian surface facing the light at 1 m).
    #[arg(long, default_value_t = sim::render::DEFAULT_EXPOSURE)]
    pub exposure: f64,
    /// Make every surface this class (painted, timber, rusted, blasted), for single-surface scenes.
    #[arg(long)]
    pub material: Option<String>,
    /// No specular lobe on any material (pure Lambertian).
    #[arg(long)]
    pub matte: bool,
    /// No procedural texture (uniform albedo per class).
    #[arg(long)]
    pub uniform: bool,
    /// Do not cast shadow rays.
    #[arg(long)]
    pub no_shadows: bool,
}

fn parse_triple(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| format!("'{x}' is not a number"))
        })
        .collect::<Result<_, _>>()?;
    match v.as_slice() {
        [a, b, c] if v.iter().all(|x| x.is_finite()) => Ok([*a, *b, *c]),
        _ => Err(format!("expected three finite numbers x,y,z, got '{s}'")),
    }
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    let args = *args.inner;
    let t0 = Instant::now();
    if args.out.is_file() {
        anyhow::bail!(
            "{}: cannot write --out: it is a file, not a folder",
            args.out.display()
        );
    }
    if args.out.is_dir() {
        let written = [
            "rgb.png",
            "depth.png",
            "camera.json",
            "labels.png",
            "truth.json",
        ]
        .map(|f| args.out.join(f));
        let outputs: Vec<(&str, Option<&std::path::Path>)> = written
            .iter()
            .map(|p| ("--out", Some(p.as_path())))
            .collect();
        super::outputs::check(&outputs, &[("--scene", Some(&args.scene))])?;
    }
    let mut scene = Scene::load(&args.scene)?;
    if let Some(name) = &args.material {
        let id = scene.class_id(name).with_context(|| {
            format!(
                "--material {name}: not a class of {} ({:?})",
                args.scene.display(),
                scene.class_names()
            )
        })?;
        scene.set_single_class(id)?;
    }
    for c in 0..scene.class_names().len() as u8 {
        let o = MaterialOverride {
            specular: args.matte.then_some(0.0),
            texture: args.uniform.then_some(0.0),
            ..Default::default()
        };
        scene.override_material(c, &o)?;
    }
    let camera = CameraIntrinsics::centred(args.width, args.height, args.focal_px)
        .with_distortion(args.distortion.unwrap_or_default());
    sim::render::check_render_size(&camera).context("--width/--height/--focal-px/--distortion")?;
    let pose = match args.camera_position {
        Some(p) => {
            let from = Point3::from(p);
            let target = Point3::from(args.look_at.unwrap_or(scene.view().point));
            anyhow::ensure!(
                (target - from).norm() > 1e-6,
                "--camera-position and the look-at point coincide"
            );
            let up = scene
                .view()
                .up
                .map(Vector3::from)
                .unwrap_or_else(Vector3::z);
            sim::camera_looking_at_up(&target, &from, &up)
        }
        None => sim::camera_at_view(scene.view(), args.distance_mm * 1e-3, args.tilt_deg)?,
    };
    anyhow::ensure!(
        args.exposure.is_finite() && args.exposure > 0.0,
        "--exposure {} must be positive",
        args.exposure
    );
    let light = LightSource::at(
        args.light_mm[0] * 1e-3,
        args.light_mm[1] * 1e-3,
        args.light_mm[2] * 1e-3,
    );
    let mut options = if args.no_noise {
        RenderOptions::noise_free()
    } else {
        RenderOptions::default()
    };
    options.seed = args.seed;
    options.exposure = args.exposure;
    options.shadows = !args.no_shadows;
    let out = sim::render(&scene, &camera, &pose, &light, &options);
    let truth = FrameTruth::new(&scene, &out.frame, &out.truth);
    let folder = super::outputs::OutputFolder::create(&args.out, "--out")?;
    out.frame.write(&args.out)?;
    truth.write(&args.out.join("truth.json"))?;
    folder.keep();
    let with_depth = out.frame.depth.data.iter().filter(|&&z| z > 0.0).count();
    let saturated = out
        .frame
        .rgb
        .data
        .chunks(3)
        .filter(|p| p.contains(&255))
        .count();
    println!(
        "wrote {} ({}x{}, scene {}, {} px with depth, {} px saturated, pixels per class {:?}) in {:.0} ms",
        args.out.display(),
        args.width,
        args.height,
        scene.name(),
        with_depth,
        saturated,
        truth.pixels_per_class,
        t0.elapsed().as_secs_f64() * 1e3
    );
    Ok(())
}
