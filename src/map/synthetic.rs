//! Synthetic observations for tests and benchmarks of fusion: a pinhole camera at a given pose
//! looks at the plane z = 0 of the root frame, painted in stripes of the classes along x (class
//! `floor(x / stripe) mod K`), with a point light at a fixed offset in the optical frame. The
//! per-pixel "classifier" is right with probability `1 − error_rate` (then it gives the true
//! class `confidence`) and otherwise confidently names a pseudo-random wrong class — independent
//! per pixel *block* of 4×4 pixels, so neighbouring pixels are correlated like real ones. Depth
//! carries a relative noise. Everything is a deterministic function of the seed.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::record::FrameId;
use super::surfel::mix64;
use super::{integrate, MapConfig, Observation, SurfelMap};
use crate::classify::PosteriorImage;
use crate::features::FeatureImage;
use crate::frame::{CameraIntrinsics, RgbImage};
use crate::reflectance::LightSource;

/// The parameters of a synthetic view.
#[derive(Debug, Clone)]
pub struct SyntheticView {
    /// Frame identity.
    pub id: FrameId,
    /// Camera intrinsics.
    pub camera: CameraIntrinsics,
    /// Camera position, root frame, metres (above the plane: z > 0).
    pub eye: Point3<f64>,
    /// Point the optical axis passes through.
    pub target: Point3<f64>,
    /// Number of classes.
    pub classes: usize,
    /// Stripe width along x, metres.
    pub stripe_m: f64,
    /// Probability the classifier gives its chosen class.
    pub confidence: f32,
    /// Fraction of 4×4 pixel blocks classified as a wrong class.
    pub error_rate: f64,
    /// If set, every pixel names class `(true + shift) mod K` with this probability.
    pub wrong_everywhere: Option<(usize, f32)>,
    /// Relative depth noise (standard-deviation-like amplitude).
    pub depth_noise: f64,
    /// Seed of the noise.
    pub seed: u64,
}

/// A rendered synthetic view: owns every per-pixel input of an [`Observation`].
#[derive(Debug, Clone)]
pub struct SyntheticFrame {
    /// Frame identity.
    pub id: FrameId,
    /// Camera optical frame → root frame.
    pub camera_to_base: Isometry3<f64>,
    /// Points, optical frame.
    pub points: Vec<Point3<f32>>,
    /// Normals, optical frame.
    pub normals: Vec<Vector3<f32>>,
    /// Posteriors.
    pub posteriors: PosteriorImage,
    /// K_d.
    pub kd: FeatureImage,
    /// Colour image.
    pub rgb: RgbImage,
    /// The light.
    pub light: LightSource,
    /// True class per pixel (255 where the ray misses the plane).
    pub truth: Vec<u8>,
}

/// The class of the striped plane at root-frame `x`: `round(x / stripe) mod K` (stripe borders at
/// odd multiples of half a stripe, which are voxel borders for cells dividing half a stripe).
pub fn stripe_class(x: f64, stripe_m: f64, classes: usize) -> usize {
    ((x / stripe_m + 0.5).floor() as i64).rem_euclid(classes as i64) as usize
}

/// The optical-frame pose of a camera at `eye` looking at `target` (ROS optical: z forward).
pub fn look_at(eye: Point3<f64>, target: Point3<f64>) -> Isometry3<f64> {
    let z = (target - eye).normalize();
    let a = if z.y.abs() < 0.9 {
        Vector3::y()
    } else {
        Vector3::x()
    };
    let x = a.cross(&z).normalize();
    let y = z.cross(&x);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        Translation3::from(eye.coords),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

fn unit_noise(seed: u64, i: u64) -> f64 {
    (mix64(seed ^ mix64(i)) >> 11) as f64 / (1u64 << 53) as f64
}

impl SyntheticView {
    /// A 1 cm-resolution-friendly default: 4 classes, 5 cm stripes, 80 % confident, 20 % of the
    /// blocks wrong, 0.2 % depth noise.
    pub fn new(
        id: FrameId,
        camera: CameraIntrinsics,
        eye: Point3<f64>,
        target: Point3<f64>,
    ) -> Self {
        SyntheticView {
            id,
            camera,
            eye,
            target,
            classes: 4,
            stripe_m: 0.05,
            confidence: 0.8,
            error_rate: 0.2,
            wrong_everywhere: None,
            depth_noise: 0.002,
            seed: 1,
        }
    }

    /// Render the view.
    pub fn render(&self) -> SyntheticFrame {
        let cam = &self.camera;
        let (w, h) = (cam.width as usize, cam.height as usize);
        let k = self.classes;
        let pose = look_at(self.eye, self.target);
        let rot = pose.rotation;
        let normal_opt = rot.inverse() * Vector3::z();
        let mut points = vec![Point3::new(f32::NAN, f32::NAN, f32::NAN); w * h];
        let mut normals = vec![Vector3::new(f32::NAN, f32::NAN, f32::NAN); w * h];
        let mut post = PosteriorImage::unclassified(w, h, k);
        let mut kd = FeatureImage::nan(w, h, 3);
        let mut rgb = RgbImage::new(w, h);
        let mut truth = vec![255u8; w * h];
        let seed = self.seed ^ self.id.hash64();
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                let ray = cam.ray(u as f64, v as f64);
                let d = rot * ray;
                if d.z >= -1e-9 {
                    continue;
                }
                let t = -self.eye.z / d.z;
                let pb = self.eye + t * d;
                let class = stripe_class(pb.x, self.stripe_m, k);
                truth[i] = class as u8;
                let noise = (unit_noise(seed, i as u64) * 2.0 - 1.0) * self.depth_noise;
                let z = t * (1.0 + noise);
                let p = ray * z;
                points[i] = Point3::new(p.x as f32, p.y as f32, p.z as f32);
                normals[i] = normal_opt.cast::<f32>();
                let block = ((v / 4) * w.div_ceil(4) + u / 4) as u64;
                let named = match self.wrong_everywhere {
                    Some((shift, _)) => (class + shift) % k,
                    None if unit_noise(seed ^ 0xB10C, block) < self.error_rate => {
                        (class + 1 + (mix64(seed ^ block) % (k as u64 - 1)) as usize) % k
                    }
                    None => class,
                };
                let conf = self.wrong_everywhere.map_or(self.confidence, |(_, c)| c);
                let row = &mut post.data[i * k..(i + 1) * k];
                for (c, x) in row.iter_mut().enumerate() {
                    *x = if c == named {
                        conf
                    } else {
                        (1.0 - conf) / (k - 1) as f32
                    };
                }
                let albedo = 0.2 + 0.6 * class as f32 / k as f32;
                kd.data[3 * i..3 * i + 3].copy_from_slice(&[albedo, albedo * 0.8, albedo * 0.5]);
                let g = (albedo * 200.0) as u8;
                rgb.data[3 * i..3 * i + 3].copy_from_slice(&[g, g, g / 2]);
            }
        }
        SyntheticFrame {
            id: self.id.clone(),
            camera_to_base: pose,
            points,
            normals,
            posteriors: post,
            kd,
            rgb,
            light: LightSource::at(0.05, -0.05, 0.0),
            truth,
        }
    }
}

impl SyntheticFrame {
    /// The frame as fusion input.
    pub fn observation(&self) -> Observation<'_> {
        Observation {
            id: &self.id,
            camera_to_base: self.camera_to_base,
            points: &self.points,
            normals: &self.normals,
            posteriors: &self.posteriors,
            kd: Some(&self.kd),
            rgb: &self.rgb,
            light: self.light,
            pixel_quality: None,
        }
    }

    /// Fraction of the plane's pixels whose most probable class is the true one.
    pub fn single_view_accuracy(&self) -> f64 {
        let (mut ok, mut n) = (0usize, 0usize);
        for (i, &t) in self.truth.iter().enumerate() {
            if t == 255 {
                continue;
            }
            if let Some((c, _)) = self.posteriors.argmax(i) {
                n += 1;
                ok += (c == t as usize) as usize;
            }
        }
        ok as f64 / n.max(1) as f64
    }
}

/// A map of `classes` fused from the synthetic views `frames` of run `source`: frame `n` looks
/// from a 96×72 camera (focal length 100 px) at eye (0.1 cos 0.9n, 0.1 sin 0.9n, 0.6) m onto the
/// origin of the striped plane, noise seed `n`, integrated with 1 cm cells under the default
/// [`MapConfig`]'s fusion rule. Enough samples per surfel for the reflectance fits; the map
/// tests and the report tests share it.
pub fn fused_orbit_map(
    source: &str,
    frames: std::ops::Range<i64>,
    classes: Vec<String>,
) -> crate::error::Result<SurfelMap> {
    let class_count = classes.len();
    let mut m = SurfelMap::new(MapConfig::default(), classes)?;
    for n in frames {
        let a = n as f64 * 0.9;
        let eye = Point3::new(0.1 * a.cos(), 0.1 * a.sin(), 0.6);
        let mut v = SyntheticView::new(
            FrameId::new(source, n),
            CameraIntrinsics::centred(96, 72, 100.0),
            eye,
            Point3::origin(),
        );
        v.seed = n as u64;
        let f = v.render();
        let r = integrate(&f.observation(), 0.01, class_count, &m.config().rule)?;
        m.add_frame(r)?;
    }
    Ok(m)
}
