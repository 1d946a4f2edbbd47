//! Diagnosis of Experiment 1's K_d errors (README, "Surface-type classification"): trains the K_d
//! classifier as `surfmap experiment` does (the same frames, seeds and stride; C and γ given, as
//! printed by the experiment) and renders Experiment 1's test samples with their ground truth.
//! Writes `OUT.train.csv` (the training K_d per class) and, per sample, one CSV row per labelled
//! pixel with depth: truth, prediction, its posterior, 8-bit colour, noise-free radiance, measured
//! and true K_d, normal error, estimated and true cos θ_i, light distance, depth.
//! `cargo run --release --example kd_diagnose -- CLASS SAMPLE C GAMMA OUT.csv` (class 0–3,
//! sample 0–2) or `-- all x C GAMMA OUT.csv` (every sample, `OUT.CLASS_SAMPLE.csv`). Environment:
//! `NO_RGB_NOISE=1` or `NO_DEPTH_NOISE=1` renders the test samples without that noise,
//! `EXPOSURE_GAIN=g` with g times the exposure, `DARK_RULE=brightest` replaces the K_d dark
//! limit by the earlier rule (no K_d where the brightest channel is below 10 DN) in training and
//! testing.

use std::io::Write;
use std::path::Path;

use surfmap::classify::experiment::{render_view, single_class_scene};
use surfmap::classify::{
    train, Classifier, PixelClasses, PredictionMode, TrainOptions, TrainingSet,
};
use surfmap::features::{FeatureKind, FeatureParams};
use surfmap::sim::{self, render::RenderOptions};
use surfmap::single_view::{analyse_with, observe};
use surfmap::{CameraIntrinsics, LightSource};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let which: Vec<(usize, usize)> = if a[1] == "all" {
        (0..4).flat_map(|c| (0..3).map(move |s| (c, s))).collect()
    } else {
        vec![(a[1].parse().unwrap(), a[2].parse().unwrap())]
    };
    let c: f64 = a[3].parse().unwrap();
    let gamma: f64 = a[4].parse().unwrap();
    let out_base = Path::new(&a[5]);
    let maps = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps");
    let l = sim::render::DEFAULT_LIGHT_OFFSET_M;
    let light = LightSource::at(l[0], l[1], l[2]);
    let cam = CameraIntrinsics::centred(640, 480, 525.0);
    let samples = [(650.0, 15.0), (800.0, 30.0), (1000.0, 45.0)];
    let brightest_rule = std::env::var("DARK_RULE").is_ok_and(|r| r == "brightest");
    let mut params = FeatureParams::default();
    if brightest_rule {
        params.kd.min_snr = 0.0;
    }
    let too_dark = |rgb: &[u8]| brightest_rule && rgb.iter().all(|&c| c < 10);
    let classes: Vec<String> = ["painted", "timber", "rusted", "blasted"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let mut set = TrainingSet::new(3);
    let mut tw = std::io::BufWriter::new(
        std::fs::File::create(out_base.with_extension("train.csv")).unwrap(),
    );
    writeln!(tw, "class,kr,kg,kb").unwrap();
    for k in 0..4 {
        let scene = single_class_scene(&maps.join("plane.json"), k).unwrap();
        let f = render_view(&scene, &cam, &light, 0.5, 0.0, 1 + k as u64).unwrap();
        let mut obs = observe(&f, Some(&light), FeatureKind::Kd, &params).unwrap();
        for i in 0..f.width() * f.height() {
            if too_dark(&f.rgb.data[3 * i..3 * i + 3]) {
                obs.features.data[3 * i..3 * i + 3].fill(f32::NAN);
            }
        }
        for i in 0..obs.features.width * obs.features.height {
            if obs.features.is_defined(i) {
                let p = obs.features.pixel(i);
                writeln!(tw, "{k},{},{},{}", p[0], p[1], p[2]).unwrap();
            }
        }
        set.add_frame(&obs.features, PixelClasses::All(k), 4, 10);
    }
    let opts = TrainOptions {
        c: Some(c),
        gamma: Some(gamma),
        ..Default::default()
    };
    let model = train(&set, FeatureKind::Kd, &classes, &opts).unwrap();
    let clf = Classifier::new(model);
    for (class, sample) in which {
        let out = if a[1] == "all" {
            out_base.with_extension(format!("{class}_{sample}.csv"))
        } else {
            out_base.to_path_buf()
        };
        let out = out.as_path();
        let scene = single_class_scene(&maps.join("plane.json"), class).unwrap();
        let (d, t) = samples[sample];
        let mut ro = RenderOptions::default().with_seed(1 + 100 + (class * 10 + sample) as u64);
        if std::env::var("NO_RGB_NOISE").is_ok() {
            ro.rgb_noise = false;
        }
        if std::env::var("NO_DEPTH_NOISE").is_ok() {
            ro.depth_noise = false;
        }
        if let Ok(g) = std::env::var("EXPOSURE_GAIN") {
            ro.exposure *= g.parse::<f64>().unwrap();
        }
        let pose = sim::camera_at_view(scene.view(), d * 1e-3, t).unwrap();
        let r = sim::render(&scene, &cam, &pose, &light, &ro);
        let view = analyse_with(
            &r.frame,
            Some(&light),
            &clf,
            &params,
            PredictionMode::Lookup,
        )
        .unwrap()
        .0;
        let mut w = std::io::BufWriter::new(std::fs::File::create(out).unwrap());
        writeln!(w, "u,v,truth,pred,pmax,dn_r,dn_g,dn_b,rad_r,rad_g,rad_b,kr,kg,kb,tkr,tkg,tkb,nerr_deg,cos_est,cos_true,r_m,z_m,lit,depth_m").unwrap();
        let (wd, _) = (r.frame.width(), r.frame.height());
        let lp = light.position_m;
        for i in 0..wd * r.frame.height() {
            let label = r.frame.labels.as_ref().unwrap().data[i];
            if label == 255 {
                continue;
            }
            let Some(p) = view.samples.point(i) else {
                continue;
            };
            let rgb = &r.frame.rgb.data[3 * i..3 * i + 3];
            let rad = r.truth.radiance[i];
            let tn = r.truth.normal[i];
            let tn = nalgebra::Vector3::new(tn[0] as f64, tn[1] as f64, tn[2] as f64);
            // true point along the pixel ray at the true depth
            let z = r.truth.depth[i] as f64;
            let ray = cam.ray((i % wd) as f64, (i / wd) as f64);
            let tp = ray * (z / ray.z);
            let lv = lp - tp;
            let rr = lv.norm();
            let cos_true = lv.dot(&tn) / rr;
            let tk = rad.map(|x| x as f64 * rr * rr / cos_true / 255.0);
            let (nerr, cos_est) = match view.samples.normal(i) {
                Some(n) => {
                    let n = nalgebra::Vector3::new(n.x as f64, n.y as f64, n.z as f64);
                    let pl = lp - nalgebra::Vector3::new(p.x as f64, p.y as f64, p.z as f64);
                    (
                        n.dot(&tn).clamp(-1.0, 1.0).acos().to_degrees(),
                        pl.dot(&n) / pl.norm(),
                    )
                }
                None => (f64::NAN, f64::NAN),
            };
            let (pred, pmax) = match view.posteriors.argmax(i) {
                Some((c, p)) if !too_dark(rgb) => (c as i64, p),
                _ => (-1, f32::NAN),
            };
            let k = view.features.pixel(i);
            writeln!(
            w,
            "{},{},{label},{pred},{pmax},{},{},{},{},{},{},{},{},{},{},{},{},{nerr},{cos_est},{cos_true},{rr},{z},{},{}",
            i % wd, i / wd, rgb[0], rgb[1], rgb[2], rad[0], rad[1], rad[2], k[0], k[1], k[2],
            tk[0], tk[1], tk[2], r.truth.lit[i] as u8, p.z
        )
        .unwrap();
        }
    }
}
