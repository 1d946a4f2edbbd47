//! The simulator's physics against hand-worked cases: depth of a plane at a known distance within
//! the Kinect noise model, labels where the patch layout projects, the Lambertian 1/r² and cos θ_i
//! law on noise-free renders (what K_d = I r² / cos θ_i relies on), shadows where the occluder's
//! shadow falls, saturation of the glossy highlight at the mirror point, the sensor noise level,
//! and bit-identical renders whatever the thread count.

use nalgebra::{Isometry3, Point3, Vector3};
use surfmap::sim::{self, render::RenderOptions, scene::Scene, Rendered};
use surfmap::{CameraIntrinsics, LightSource};

fn maps(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("maps")
        .join(name)
}

fn scene_from(json: &str) -> Scene {
    Scene::from_description(serde_json::from_str(json).unwrap()).unwrap()
}

/// The painted plane of [`plane_scene`] with neither specular lobe nor texture (a uniform
/// Lambertian surface), plus the `extra` surfaces.
fn matte_painted_plane(extra: &str) -> Scene {
    plane_scene(
        "painted",
        r#""painted":{"specular":0.0,"texture":0.0}"#,
        "",
        extra,
    )
}

/// A plane at y = 0 facing −y, one class, optionally with extra surfaces and patches.
fn plane_scene(class: &str, materials: &str, patches: &str, extra: &str) -> Scene {
    scene_from(&format!(
        r#"{{"name":"t","classes":["painted","timber","rusted","blasted"],
        "materials": {{ {materials} }},
        "view":{{"point":[0,0,0],"normal":[0,-1,0],"tilt_towards":[1,0,0],"up":[0,0,1]}},
        "surfaces":[{{"type":"quad","name":"plane","origin":[-3,0,-3],"u":[6,0,0],"v":[0,0,6],
          "class":"{class}","patches":[{patches}]}} {extra}]}}"#
    ))
}

fn light() -> LightSource {
    LightSource::at(0.06, -0.04, 0.0)
}

fn render_at(
    scene: &Scene,
    cam: &CameraIntrinsics,
    d: f64,
    tilt: f64,
    o: &RenderOptions,
) -> (Rendered, Isometry3<f64>) {
    let pose = sim::camera_at_view(scene.view(), d, tilt).unwrap();
    (sim::render(scene, cam, &pose, &light(), o), pose)
}

#[test]
fn plane_depth_is_within_the_noise_model() {
    let scene = Scene::load(&maps("plane.json")).unwrap();
    let cam = CameraIntrinsics::centred(640, 480, 525.0);
    for d in [0.6, 0.9] {
        let (r, _) = render_at(
            &scene,
            &cam,
            d,
            0.0,
            &RenderOptions::default().with_seed(11),
        );
        // perpendicular plane: z = d for every pixel
        let mut zs = Vec::new();
        for v in 190..290 {
            for u in 270..370 {
                if let Some(z) = r.frame.depth.get(u, v) {
                    zs.push(z as f64);
                }
            }
        }
        assert!(zs.len() > 9900, "holes on a frontal plane: {}", zs.len());
        let n = zs.len() as f64;
        let mean = zs.iter().sum::<f64>() / n;
        let sd = (zs.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / n).sqrt();
        // Nguyen et al. axial model near the axis plus 1 mm rounding
        let model = ((0.0012 + 0.0019 * (d - 0.4f64).powi(2)).powi(2) + 1e-6 / 12.0).sqrt();
        assert!((mean - d).abs() < 1e-4, "mean {mean} at {d}");
        assert!(
            (sd / model - 1.0).abs() < 0.05,
            "sd {sd} vs model {model} at {d}"
        );
        // the true depth is exactly d
        let t = r.truth.depth[240 * 640 + 320] as f64;
        assert!((t - d).abs() < 1e-6);
        // noise-free: exactly d in whole millimetres
        let (r, _) = render_at(&scene, &cam, d, 0.0, &RenderOptions::noise_free());
        assert!(r
            .frame
            .depth
            .data
            .iter()
            .all(|&z| (z as f64 - d).abs() < 1e-6));
    }
}

#[test]
fn labels_follow_the_patch_layout() {
    // rusted rect x ∈ [0.05, 0.15], z ∈ [−0.10, 0.02] on the plane (face u = x + 3, v = z + 3)
    let scene = plane_scene(
        "painted",
        "",
        r#"{"class":"rusted","rect":[3.05,2.90,3.15,3.02]}"#,
        "",
    );
    let cam = CameraIntrinsics::centred(640, 480, 525.0);
    let (r, _) = render_at(&scene, &cam, 0.5, 0.0, &RenderOptions::default());
    let labels = r.frame.labels.unwrap();
    // camera at (0, −0.5, 0): pixel u = cx + f x / 0.5, v = cy − f z / 0.5
    let (u0, u1) = (319.5 + 1050.0 * 0.05, 319.5 + 1050.0 * 0.15);
    let (v0, v1) = (239.5 - 1050.0 * 0.02, 239.5 + 1050.0 * 0.10);
    let (mut inside, mut outside) = (0, 0);
    for v in 0..480 {
        for u in 0..640 {
            let (fu, fv) = (u as f64, v as f64);
            let l = labels.data[v * 640 + u];
            if fu > u0 + 1.0 && fu < u1 - 1.0 && fv > v0 + 1.0 && fv < v1 - 1.0 {
                assert_eq!(l, 2, "pixel ({u},{v}) inside the patch");
                inside += 1;
            } else if fu < u0 - 1.0 || fu > u1 + 1.0 || fv < v0 - 1.0 || fv > v1 + 1.0 {
                assert_eq!(l, 0, "pixel ({u},{v}) outside the patch");
                outside += 1;
            }
        }
    }
    assert!(inside > 12000 && outside > 280000, "{inside} {outside}");
}

#[test]
fn lambert_inverse_square_and_cosine_law() {
    // uniform matte surface: I r² / cos θ_i = E k_d for every pixel, distance and angle
    let scene = matte_painted_plane("");
    let kd = scene.material(0).albedo;
    let cam = CameraIntrinsics::centred(320, 240, 262.5);
    let o = RenderOptions::noise_free();
    let s = light().position_m;
    let (mut g_min, mut g_max) = (255u8, 0u8);
    for d in [0.5, 0.75, 1.0] {
        for tilt in [0.0, 20.0, 45.0] {
            let (r, _) = render_at(&scene, &cam, d, tilt, &o);
            let mut ratios = vec![Vec::new(); 3];
            for v in 0..240 {
                for u in 0..320 {
                    let i = v * 320 + u;
                    let z = r.truth.depth[i] as f64;
                    if z <= 0.0 {
                        continue;
                    }
                    let p = cam.back_project(u as f64, v as f64, z).coords;
                    let n = Vector3::from(r.truth.normal[i].map(|x| x as f64));
                    let to_l = s - p;
                    let rr = to_l.norm();
                    let cos = n.dot(&to_l) / rr;
                    let px = r.frame.rgb.get(u, v);
                    for c in 0..3 {
                        let want = o.exposure * kd[c];
                        // the float radiance obeys the law exactly
                        let k = r.truth.radiance[i][c] as f64 * rr * rr / cos;
                        assert!(
                            (k / want - 1.0).abs() < 1e-5,
                            "radiance law at d {d} tilt {tilt}: {k} vs {want}"
                        );
                        let iv = px[c] as f64;
                        if (10.0..250.0).contains(&iv) {
                            let k8 = iv * rr * rr / cos / want;
                            // 8-bit rounding is at most half a DN: |iv / I − 1| ≤ 0.5 / I ≤ 0.5 / (iv − 0.5)
                            assert!(
                                (k8 - 1.0).abs() <= 0.5 / (iv - 0.5) + 1e-5,
                                "pixel ({u},{v}) c{c}: {k8}"
                            );
                            ratios[c].push(k8);
                        }
                    }
                    g_min = g_min.min(px[1]);
                    g_max = g_max.max(px[1]);
                }
            }
            for (c, rs) in ratios.iter_mut().enumerate() {
                assert!(
                    rs.len() > 20000,
                    "d {d} tilt {tilt} c{c}: {} pixels",
                    rs.len()
                );
                rs.sort_by(|a, b| a.partial_cmp(b).unwrap());
                let med = rs[rs.len() / 2];
                assert!(
                    (med - 1.0).abs() < 0.01,
                    "d {d} tilt {tilt} c{c}: median {med}"
                );
            }
        }
    }
    // while the raw intensity varies several-fold over the same range
    assert!(
        g_max as f64 / g_min.max(1) as f64 > 3.0,
        "G {g_min}..{g_max}"
    );
}

#[test]
fn shadow_falls_where_the_occluder_projects_from_the_light() {
    // a 4 cm square at y = −0.1 between the camera (y = −0.5) and the plane
    let occluder = r#",{"type":"quad","name":"occluder","origin":[-0.02,-0.1,-0.02],"u":[0.04,0,0],"v":[0,0,0.04],"class":"timber"}"#;
    let scene = matte_painted_plane(occluder);
    let cam = CameraIntrinsics::centred(640, 480, 525.0);
    let (r, pose) = render_at(&scene, &cam, 0.5, 0.0, &RenderOptions::noise_free());
    let lw = pose * Point3::from(light().position_m);
    // light at world (0.06, −0.5, 0.04); shadow on y = 0 scaled by 0.5 / 0.4 about the light
    assert!((lw - Point3::new(0.06, -0.5, 0.04)).norm() < 1e-12);
    let k = 1.25;
    let (x0, x1) = (lw.x + k * (-0.02 - lw.x), lw.x + k * (0.02 - lw.x));
    let (z0, z1) = (lw.z + k * (-0.02 - lw.z), lw.z + k * (0.02 - lw.z));
    let plane_face = scene
        .faces()
        .iter()
        .position(|f| f.name == "plane")
        .unwrap() as u32;
    let (mut dark, mut lit) = (0, 0);
    for v in 0..480 {
        for u in 0..640 {
            let i = v * 640 + u;
            if r.truth.surface[i] != plane_face {
                continue;
            }
            let z = r.truth.depth[i] as f64;
            let w = pose * cam.back_project(u as f64, v as f64, z);
            let px = r.frame.rgb.get(u, v);
            let m = 0.001;
            if w.x > x0 + m && w.x < x1 - m && w.z > z0 + m && w.z < z1 - m {
                assert_eq!(px, [0, 0, 0], "({u},{v}) should be in shadow");
                assert!(!r.truth.lit[i]);
                dark += 1;
            } else if (w.x < x0 - 2.0 * m
                || w.x > x1 + 2.0 * m
                || w.z < z0 - 2.0 * m
                || w.z > z1 + 2.0 * m)
                && w.x.abs() < 0.1
                && w.z.abs() < 0.1
            {
                assert!(px.iter().all(|&c| c > 0), "({u},{v}) should be lit: {px:?}");
                lit += 1;
            }
        }
    }
    assert!(dark > 300 && lit > 10000, "{dark} shadow pixels, {lit} lit");
    // without shadow rays the same pixels are lit
    let mut o = RenderOptions::noise_free();
    o.shadows = false;
    let (r2, _) = render_at(&scene, &cam, 0.5, 0.0, &o);
    assert!(
        r2.truth.lit.iter().filter(|&&l| !l).count() < r.truth.lit.iter().filter(|&&l| !l).count()
    );
}

#[test]
fn glossy_highlight_saturates_at_the_mirror_point() {
    let scene = Scene::load(&maps("calibration_plane.json")).unwrap();
    let cam = CameraIntrinsics::centred(640, 480, 525.0);
    let (r, _) = render_at(
        &scene,
        &cam,
        0.5,
        0.0,
        &RenderOptions::default().with_seed(2),
    );
    let (mut n, mut su, mut sv) = (0.0, 0.0, 0.0);
    for v in 0..480 {
        for u in 0..640 {
            let px = r.frame.rgb.get(u, v);
            if px == [255, 255, 255] {
                n += 1.0;
                su += u as f64;
                sv += v as f64;
                assert!(r.truth.radiance[v * 640 + u][0] > 240.0);
            }
        }
    }
    assert!(n > 100.0, "only {n} saturated pixels");
    // mirror point of light S on the plane z = 0.5: P = S' · 0.5 / S'_z with S' = (Sx, Sy, 1 − Sz)
    let s = light().position_m;
    let (pu, pv) = (
        319.5 + 525.0 * s.x / (1.0 - s.z),
        239.5 + 525.0 * s.y / (1.0 - s.z),
    );
    let (cu, cv) = (su / n, sv / n);
    assert!(
        (cu - pu).abs() < 2.0 && (cv - pv).abs() < 2.0,
        "centroid ({cu},{cv}) vs ({pu},{pv})"
    );
    // the rest of the frame is well below saturation
    let bright = r
        .frame
        .rgb
        .data
        .chunks(3)
        .filter(|p| p.contains(&255))
        .count() as f64;
    assert!(bright < 0.05 * 640.0 * 480.0, "{bright}");
}

#[test]
fn working_range_is_neither_black_nor_saturated() {
    let cam = CameraIntrinsics::centred(320, 240, 262.5);
    for class in ["timber", "rusted", "blasted"] {
        let scene = plane_scene(class, "", "", "");
        let (near, _) = render_at(&scene, &cam, 0.5, 0.0, &RenderOptions::default());
        let sat = near.frame.rgb.data.iter().filter(|&&c| c == 255).count();
        assert!(
            sat * 1000 < near.frame.rgb.data.len(),
            "{class}: {sat} saturated samples at 0.5 m"
        );
        let (far, _) = render_at(&scene, &cam, 1.0, 45.0, &RenderOptions::default());
        for c in 0..3 {
            let mut ch: Vec<u8> = far
                .frame
                .rgb
                .data
                .iter()
                .skip(c)
                .step_by(3)
                .copied()
                .collect();
            ch.sort();
            let med = ch[ch.len() / 2];
            assert!(med >= 3, "{class} channel {c}: median {med} DN at 1 m, 45°");
        }
    }
}

#[test]
fn colour_noise_matches_shot_plus_read_model() {
    let scene = matte_painted_plane("");
    let cam = CameraIntrinsics::centred(640, 480, 525.0);
    let o = RenderOptions::default().with_seed(5);
    let (r, _) = render_at(&scene, &cam, 0.7, 0.0, &o);
    let (mut sum2, mut model, mut n) = (0.0, 0.0, 0.0);
    for v in 140..340 {
        for u in 220..420 {
            let i = v * 640 + u;
            let px = r.frame.rgb.get(u, v);
            for (&p, &x) in px.iter().zip(&r.truth.radiance[i]) {
                let x = x as f64;
                sum2 += (p as f64 - x).powi(2);
                model += x / o.electrons_per_dn + o.read_noise_dn.powi(2) + 1.0 / 12.0;
                n += 1.0;
            }
        }
    }
    let ratio = (sum2 / model).sqrt();
    assert!(
        (ratio - 1.0).abs() < 0.03,
        "noise sd / model sd = {ratio} over {n} samples"
    );
}

#[test]
fn identical_on_one_or_two_threads() {
    let scene = Scene::load(&maps("bridge_channel.json")).unwrap();
    let cam = CameraIntrinsics::centred(320, 240, 262.5);
    let pose = sim::camera_at_view(scene.view(), 0.6, 30.0).unwrap();
    let o = RenderOptions::default().with_seed(77);
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| sim::render(&scene, &cam, &pose, &light(), &o))
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.frame, b.frame);
    let c = sim::render(&scene, &cam, &pose, &light(), &o.with_seed(78));
    assert_ne!(a.frame.rgb, c.frame.rgb);
    assert_eq!(a.frame.labels, c.frame.labels);
}

#[test]
fn depth_holes_at_grazing_incidence() {
    let scene = Scene::load(&maps("plane.json")).unwrap();
    let cam = CameraIntrinsics::centred(320, 240, 262.5);
    let o = RenderOptions::default().with_seed(4);
    let (r, _) = render_at(&scene, &cam, 0.8, 72.0, &o);
    let limit = o.grazing_limit_deg.to_radians().cos();
    let (mut steep, mut fine) = (0, 0);
    for v in 1..239 {
        for u in 1..319 {
            let i = v * 320 + u;
            // (parts of the plane are nearer than the sensor's minimum range: not tested here)
            let z = r.truth.depth[i] as f64;
            if z < o.min_range_m || z > o.max_range_m {
                continue;
            }
            let ray = cam.ray(u as f64, v as f64).normalize();
            let n = Vector3::from(r.truth.normal[i].map(|x| x as f64));
            let cos = -ray.dot(&n);
            if cos < limit {
                assert_eq!(r.frame.depth.get(u, v), None, "({u},{v}) at cos {cos}");
                steep += 1;
            } else if cos > limit + 0.1 {
                assert!(r.frame.depth.get(u, v).is_some(), "({u},{v}) at cos {cos}");
                fine += 1;
            }
        }
    }
    assert!(
        steep > 1000 && fine > 1000,
        "{steep} grazing, {fine} measured"
    );
    // switched off, every hit has depth
    let (r, _) = render_at(&scene, &cam, 0.8, 72.0, &RenderOptions::noise_free());
    let hits = r.truth.depth.iter().filter(|&&z| z > 0.0).count();
    let measured = r.frame.depth.data.iter().filter(|&&z| z > 0.0).count();
    assert_eq!(hits, measured);
}

#[test]
fn depth_holes_behind_occluding_edges() {
    let occluder = r#",{"type":"quad","name":"occluder","origin":[-0.05,-0.2,-0.05],"u":[0.1,0,0],"v":[0,0,0.1],"class":"timber"}"#;
    let scene = plane_scene("painted", "", "", occluder);
    let cam = CameraIntrinsics::centred(320, 240, 262.5);
    let (r, _) = render_at(&scene, &cam, 0.6, 0.0, &RenderOptions::default());
    let occ = scene
        .faces()
        .iter()
        .position(|f| f.name == "occluder")
        .unwrap() as u32;
    let near_occluder = |u: usize, v: usize, radius: isize| {
        (-radius..=radius).any(|dy| {
            (-radius..=radius).any(|dx| {
                let (x, y) = (u as isize + dx, v as isize + dy);
                (0..320).contains(&x)
                    && (0..240).contains(&y)
                    && r.truth.surface[y as usize * 320 + x as usize] == occ
            })
        })
    };
    let (mut edge, mut clear) = (0, 0);
    for v in 0..240 {
        for u in 0..320 {
            if r.truth.surface[v * 320 + u] == occ {
                continue;
            }
            if near_occluder(u, v, 1) {
                assert_eq!(
                    r.frame.depth.get(u, v),
                    None,
                    "background ({u},{v}) beside the edge"
                );
                edge += 1;
            } else if !near_occluder(u, v, 3) && (40..280).contains(&u) && (40..200).contains(&v) {
                assert!(r.frame.depth.get(u, v).is_some(), "({u},{v})");
                clear += 1;
            }
        }
    }
    assert!(
        edge > 200 && clear > 10000,
        "{edge} edge holes, {clear} clear"
    );
    // the occluder's own pixels keep their depth (it is the near side)
    let centre = 120 * 320 + 160;
    assert_eq!(r.truth.surface[centre], occ);
    assert!(r.frame.depth.data[centre] > 0.0);
}
