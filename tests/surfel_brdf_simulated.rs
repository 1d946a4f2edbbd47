//! The per-surfel BRDF fit end to end on the simulator: views of a plane of one known material
//! are rendered (sensor noise, depth noise, 8-bit quantisation), run through the single-view
//! geometry (depth → points → PCA normals), fused into a surfel map, and every surfel is fitted
//! from the reflectance samples the map kept. The simulator renders paper 1's Torrance–Sparrow
//! model (`src/sim/material.rs`), not Ashikhmin–Shirley, so the comparable quantities are checked
//! (`surfmap::brdf::surfel` module doc): R_d against the R_d the model's diffuse term fits to the
//! simulated Lambertian albedo at each surfel's own sample geometry, and for the lobe n_x, n_y
//! against `1/σ²` and R_s against `8 k_s/(n + 1)`. The light intensity scale is the simulator's
//! exposure / 255, the unit chain under test (samples in 8-bit value / 255, `E = E₁ / r²`).

use nalgebra::{Point3, Vector3};
use surfmap::brdf::surfel::{
    fit_map, lambertian_rd, light_samples, principal_axes, surfel_frame,
    torrance_sparrow_equivalent, SurfelFitOptions,
};
use surfmap::classify::PosteriorImage;
use surfmap::features::{FeatureKind, FeatureParams};
use surfmap::map::{integrate, FrameId, MapConfig, Observation, SurfelMap};
use surfmap::reflectance::LightSource;
use surfmap::sim::material::{Material, MaterialOverride};
use surfmap::sim::render::{render, RenderOptions, DEFAULT_EXPOSURE, DEFAULT_LIGHT_OFFSET_M};
use surfmap::sim::scene::Scene;
use surfmap::sim::view::camera_looking_at;
use surfmap::CameraIntrinsics;

fn luminance(c: [f64; 3]) -> f64 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

/// Median of the finite values (NaN when there are none).
fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

struct Measured {
    fitted: usize,
    /// Of those, surfels with a resolved lobe.
    lobes: usize,
    /// Over surfels with a lobe: median |relative error| of R_d (1 − R_s) against the Lambertian
    /// equivalent of the albedo.
    rd_rel: f64,
    /// Over surfels without a lobe: median |relative error| of R_d against the diffuse-only fit of
    /// the noise-free simulated values at the same geometry.
    rd_rel_diffuse: f64,
    /// Over surfels without a lobe: median signed relative difference of R_d from the Lambertian
    /// equivalent of the albedo (the lobe's light the diffuse term takes up).
    rd_over_lambert: f64,
    /// Medians over the surfels with a lobe.
    rs: f64,
    /// Median R_s over all fitted surfels.
    rs_all: f64,
    nx: f64,
    ny: f64,
    material: Material,
}

/// Render `views` views of the plane (facing −y, centre at the origin) in `class` with the
/// override, fuse them, fit every surfel, and compare the fitted surfels within 4 cm of the
/// centre.
fn fuse_and_fit(class: &str, o: MaterialOverride, views: usize) -> Measured {
    let mut scene = Scene::load(std::path::Path::new("maps/plane.json")).unwrap();
    let id = scene.class_id(class).unwrap();
    scene.set_single_class(id).unwrap();
    scene.override_material(id, &o).unwrap();
    let material = *scene.material(id);
    let camera = CameraIntrinsics::centred(160, 120, 140.0);
    let light = LightSource::at(
        DEFAULT_LIGHT_OFFSET_M[0],
        DEFAULT_LIGHT_OFFSET_M[1],
        DEFAULT_LIGHT_OFFSET_M[2],
    );
    let classes: Vec<String> = scene.class_names().to_vec();
    let mut map = SurfelMap::new(MapConfig::default(), classes.clone()).unwrap();
    let target = Point3::origin();
    for k in 0..views {
        // a cone of view directions up to 35° off the normal, 0.5–0.7 m away, golden-angle spaced
        let t = (k as f64 + 0.5) / views as f64;
        let theta = 35f64.to_radians() * t.sqrt();
        let phi = k as f64 * 2.399_963;
        let dist = 0.5 + 0.2 * ((k * 7) % views) as f64 / views as f64;
        let dir = Vector3::new(
            theta.sin() * phi.cos(),
            -theta.cos(),
            theta.sin() * phi.sin(),
        );
        let eye = target + dir * dist;
        let pose = camera_looking_at(&target, &eye);
        let r = render(
            &scene,
            &camera,
            &pose,
            &light,
            &RenderOptions::default().with_seed(k as u64 + 1),
        );
        let obs = surfmap::single_view::observe(
            &r.frame,
            Some(&light),
            FeatureKind::Kd,
            &FeatureParams::default(),
        )
        .unwrap();
        let n = r.frame.rgb.width * r.frame.rgb.height;
        let mut post = PosteriorImage::unclassified(r.frame.rgb.width, r.frame.rgb.height, 4);
        for i in 0..n {
            if obs.samples.point(i).is_some() {
                post.data[4 * i..4 * i + 4].copy_from_slice(&[0.7, 0.1, 0.1, 0.1]);
            }
        }
        let fid = FrameId::new("sim", k as i64);
        let o = Observation {
            id: &fid,
            camera_to_base: pose,
            points: &obs.samples.cloud.points,
            normals: &obs.samples.normals.normals,
            posteriors: &post,
            kd: obs.samples.kd.as_ref(),
            rgb: &r.frame.rgb,
            light,
            pixel_quality: None,
        };
        let rec = integrate(&o, map.config().cell_size_m, 4, &map.config().rule).unwrap();
        map.add_frame(rec).unwrap();
    }
    let opts = SurfelFitOptions {
        light_intensity: DEFAULT_EXPOSURE / 255.0,
        ..SurfelFitOptions::default()
    };
    let axes = principal_axes(&map);
    let fits = fit_map(&map, &axes, &opts);
    let albedo = luminance(material.albedo);
    let (mut rd_rel, mut rs, mut nx, mut ny) = (vec![], vec![], vec![], vec![]);
    let mut fitted = 0;
    let mut rs_all = vec![];
    let mut lobes = 0;
    let mut rd_rel_diffuse = vec![];
    let mut rd_over_lambert = vec![];
    for (s, f) in map.surfels().iter().zip(&fits) {
        if s.position().coords.norm() > 0.04 {
            continue;
        }
        let Some(b) = f.fit else { continue };
        lobes += f.lobe as usize;
        fitted += 1;
        let frame = surfel_frame(&s.normal(), &axes);
        rs_all.push(b.params.rs);
        let want = lambertian_rd(albedo, &light_samples(&s.samples, &opts), &frame);
        if f.lobe {
            // the effective diffuse reflectance R_d (1 − R_s) against the Lambertian equivalent
            rd_rel.push((b.params.rd * (1.0 - b.params.rs) - want) / want);
            rs.push(b.params.rs);
            nx.push(b.params.nx);
            ny.push(b.params.ny);
        } else {
            // no lobe resolved: the diffuse-only fit of the noise-free simulated values
            let truth = diffuse_only_truth(&material, &light_samples(&s.samples, &opts), &frame);
            rd_rel_diffuse.push((b.params.rd - truth) / truth);
            rd_over_lambert.push((b.params.rd - want) / want);
        }
    }
    Measured {
        fitted,
        lobes,
        rd_rel: median(rd_rel.iter().map(|x| x.abs()).collect()),
        rs_all: median(rs_all),
        rd_over_lambert: median(rd_over_lambert),
        rd_rel_diffuse: median(rd_rel_diffuse.iter().map(|x| x.abs()).collect()),
        rs: median(rs),
        nx: median(nx),
        ny: median(ny),
        material,
    }
}

/// The R_d of the diffuse-only fit (R_s = 0, cosine-weighted least squares) to the noise-free
/// Torrance–Sparrow values the simulator renders (luminance, true normal −y) at the samples'
/// geometry: what a fit without a lobe can at best give.
fn diffuse_only_truth(
    m: &Material,
    samples: &[surfmap::brdf::LightSample],
    frame: &surfmap::brdf::TangentFrame,
) -> f64 {
    let n = -Vector3::y();
    let (mut num, mut den) = (0.0, 0.0);
    for s in samples {
        let Some(t) =
            surfmap::brdf::SampleTerms::new(frame, &s.light_dir, &s.view_dir, s.intensity)
        else {
            continue;
        };
        let (ci, cr) = (n.dot(&s.light_dir), n.dot(&s.view_dir));
        let alpha = n
            .dot(&(s.light_dir + s.view_dir).normalize())
            .clamp(-1.0, 1.0)
            .acos();
        let v = s.intensity
            * Material::torrance_sparrow(
                luminance(m.albedo),
                m.specular,
                m.roughness_rad,
                ci,
                cr,
                alpha,
            );
        let (w2, a) = (t.cos_i * t.cos_i, t.g * t.a);
        num += w2 * v * a;
        den += w2 * a * a;
    }
    num / den
}

fn uniform(specular: Option<f64>, roughness: Option<f64>) -> MaterialOverride {
    MaterialOverride {
        texture: Some(0.0),
        specular,
        roughness_rad: roughness,
        ..Default::default()
    }
}

#[test]
fn glossy_lobe_is_recovered_from_fused_views() {
    // k_s = 0.3, σ = 0.2 rad: n = 25, R_s = 0.092 (equivalent lobe)
    let m = fuse_and_fit("painted", uniform(Some(0.3), Some(0.2)), 30);
    let want = torrance_sparrow_equivalent(m.material.specular, m.material.roughness_rad);
    println!(
        "glossy: {} surfels ({} with a lobe), R_d(1-R_s) median rel. error {:.4} (without a lobe: R_d {:.4}), R_s {:.4} (want {:.4}), n_x {:.2}, n_y {:.2} (want {:.2})",
        m.fitted, m.lobes, m.rd_rel, m.rd_rel_diffuse, m.rs, want.rs, m.nx, m.ny, want.nx
    );
    assert!(
        m.fitted >= 30,
        "{} fitted surfels near the centre",
        m.fitted
    );
    assert!(
        m.lobes * 3 >= m.fitted * 2,
        "{} of {} resolve the lobe",
        m.lobes,
        m.fitted
    );
    // The Gaussian facet lobe has heavier tails than cosⁿ; the diffuse term takes them up
    // (measured +5.2 %), and the R_s equivalence matches peak heights only (measured −12 %).
    assert!(m.rd_rel < 0.08, "R_d median relative error {}", m.rd_rel);
    assert!(
        (m.rs / want.rs - 1.0).abs() < 0.2,
        "R_s {} vs {}",
        m.rs,
        want.rs
    );
    for n in [m.nx, m.ny] {
        assert!((n / want.nx - 1.0).abs() < 0.15, "n {n} vs {}", want.nx);
    }
}

#[test]
fn matte_surface_gives_its_albedo_and_no_lobe() {
    // timber: k_s = 0 (pure Lambert)
    let m = fuse_and_fit("timber", uniform(None, None), 24);
    println!(
        "matte: {} surfels ({} with a lobe), R_d median rel. error {:.4}, R_s {:.4}",
        m.fitted, m.lobes, m.rd_rel_diffuse, m.rs_all
    );
    assert!(
        m.fitted >= 30,
        "{} fitted surfels near the centre",
        m.fitted
    );
    assert!(
        m.rd_rel_diffuse < 0.02,
        "R_d median relative error {}",
        m.rd_rel_diffuse
    );
    assert!(
        m.rs_all < 0.01,
        "R_s {} on a surface without a lobe",
        m.rs_all
    );
    assert!(
        m.lobes * 10 <= m.fitted,
        "{} of {} surfels claim a lobe",
        m.lobes,
        m.fitted
    );
}

#[test]
fn weak_broad_lobe_of_grit_blasted_steel() {
    // the default blasted material: k_s = 0.05, σ = 0.35 rad (n = 8.2, R_s = 0.043), uniform
    let m = fuse_and_fit("blasted", uniform(None, None), 30);
    let want = torrance_sparrow_equivalent(m.material.specular, m.material.roughness_rad);
    println!(
        "blasted: {} surfels ({} with a lobe), R_d median rel. error vs diffuse-only truth {:.4}, R_d over the Lambertian equivalent {:+.4}, R_s {:.4} (lobe-equivalent {:.4}, n {:.2})",
        m.fitted, m.lobes, m.rd_rel_diffuse, m.rd_over_lambert, m.rs_all, want.rs, want.nx
    );
    assert!(
        m.fitted >= 30,
        "{} fitted surfels near the centre",
        m.fitted
    );
    // This lobe is too weak and too broad to separate from the diffuse term at these views: the
    // surfels are fitted diffuse-only and R_d takes up the lobe's light, as the diffuse-only fit
    // of the noise-free simulated values does.
    assert!(
        m.lobes * 10 <= m.fitted,
        "{} of {} claim a lobe",
        m.lobes,
        m.fitted
    );
    assert!(
        m.rd_rel_diffuse < 0.02,
        "R_d median relative error {}",
        m.rd_rel_diffuse
    );
}
