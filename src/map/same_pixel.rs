//! Same-pixel comparison of the single-view core and the fused map: the like-for-like figure
//! behind "fusion beats a single view". For every labelled pixel (ground truth, e.g. the
//! simulator's label images) of every fused frame, the pixel is looked up in the *final* map at
//! the voxel of its point under the integration's association rule
//! ([`super::integrate::Association`]: the frame's own camera pose from forward
//! kinematics, `round(T p / cell)` in the URDF root frame), and two classes are compared with its
//! label: the single-view class (argmax of the pixel's posterior, as `FrameReport` counts it) and
//! the fused class of that surfel (argmax of its belief, as [`super::evaluate`] counts it).
//!
//! Two pixel sets are reported, so neither side is flattered:
//! - **classified**: labelled pixels the single-view core classified. Both accuracies are over
//!   exactly these pixels; a pixel whose voxel has no surfel in the final map (possible when the
//!   pixel itself was not fused, e.g. beyond the incidence limit, and no other pixel filled its
//!   voxel) counts as wrong for the map.
//! - **all with depth**: every labelled pixel with a valid point. Single-view counts an
//!   unclassified pixel as wrong; the map counts a pixel whose voxel has no surfel as wrong.
//!
//! A frame's pixels are first tallied ([`PixelTally`]: counts per voxel, true class and
//! single-view class, a few thousand entries per frame instead of one per pixel), so the
//! comparison can wait until the whole log is fused and costs one map look-up per entry.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::integrate::{Association, Observation};
use super::{belief, SurfelMap, VoxelKey};
use crate::error::{Error, Result};
use crate::frame::IGNORE_LABEL;
use crate::geometry::cloud::is_valid_point;

/// Packed key of a pixel whose point lies outside the representable grid (real keys use 63 bits).
const NO_VOXEL: u64 = u64::MAX;
/// Image rows per parallel block of the tally.
const ROWS_PER_BLOCK: usize = 16;
/// Single-view class of an unclassified pixel (maps have at most 255 classes: 0–254).
const UNCLASSIFIED: u8 = 255;

/// Labelled pixels of one frame that share a voxel, a true class and a single-view class.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct TallyEntry {
    key: u64,
    truth: u8,
    single_view: u8,
    pixels: u32,
}

/// One frame's labelled pixels with a valid point, counted per (voxel by the integration's
/// association rule, true class, single-view class or unclassified).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PixelTally {
    entries: Vec<TallyEntry>,
}

impl PixelTally {
    /// Tally the labelled pixels of `obs` (`labels`: one class index per pixel, row-major like
    /// the observation, [`IGNORE_LABEL`] = no truth) for a map with cells of `cell_size_m`.
    pub fn of_observation(obs: &Observation<'_>, labels: &[u8], cell_size_m: f64) -> Result<Self> {
        let n = obs.posteriors.width * obs.posteriors.height;
        if labels.len() != n || obs.points.len() != n {
            return Err(Error::InvalidInput(format!(
                "frame {}: {} labels and {} points for {}x{} posteriors",
                obs.id,
                labels.len(),
                obs.points.len(),
                obs.posteriors.width,
                obs.posteriors.height
            )));
        }
        let association = Association::new(&obs.camera_to_base, cell_size_m);
        let width = obs.posteriors.width.max(1);
        // Blocks of rows in parallel, each run-length encoded (neighbouring pixels mostly share
        // voxel, label and class), then one sort: the result does not depend on the threads.
        let block = width * ROWS_PER_BLOCK;
        let mut entries: Vec<TallyEntry> = labels
            .par_chunks(block)
            .enumerate()
            .flat_map_iter(|(b, rows)| {
                let mut out: Vec<TallyEntry> = Vec::new();
                for (j, &truth) in rows.iter().enumerate() {
                    let i = b * block + j;
                    let p = &obs.points[i];
                    if truth == IGNORE_LABEL || !is_valid_point(p) {
                        continue;
                    }
                    let key = association.voxel_of_point(p).unwrap_or(NO_VOXEL);
                    let single_view = obs
                        .posteriors
                        .argmax(i)
                        .map_or(UNCLASSIFIED, |(c, _)| c as u8);
                    match out.last_mut() {
                        Some(e)
                            if e.key == key && e.truth == truth && e.single_view == single_view =>
                        {
                            e.pixels += 1
                        }
                        _ => out.push(TallyEntry {
                            key,
                            truth,
                            single_view,
                            pixels: 1,
                        }),
                    }
                }
                out
            })
            .collect();
        entries.par_sort_unstable_by_key(|e| (e.key, e.truth, e.single_view));
        entries.dedup_by(|b, a| {
            let same = (a.key, a.truth, a.single_view) == (b.key, b.truth, b.single_view);
            if same {
                a.pixels += b.pixels;
            }
            same
        });
        Ok(PixelTally { entries })
    }

    /// Labelled pixels with a valid point.
    pub fn labelled_pixels(&self) -> u64 {
        self.entries.iter().map(|e| e.pixels as u64).sum()
    }

    /// Of them, the pixels the single-view core classified.
    pub fn classified_pixels(&self) -> u64 {
        self.entries
            .iter()
            .filter(|e| e.single_view != UNCLASSIFIED)
            .map(|e| e.pixels as u64)
            .sum()
    }
}

/// Pixel counts of one frame (or of all frames) in the comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct PixelCounts {
    /// Labelled pixels with a valid point.
    pub labelled: u64,
    /// Of them, classified by the single-view core.
    pub classified: u64,
    /// Classified pixels whose single-view class is the label.
    pub single_view_correct: u64,
    /// Classified pixels whose surfel's fused class is the label.
    pub fused_correct_classified: u64,
    /// Classified pixels whose voxel has no surfel in the map.
    pub classified_without_surfel: u64,
    /// Labelled pixels (classified or not) whose surfel's fused class is the label.
    pub fused_correct: u64,
    /// Labelled pixels whose voxel has no surfel in the map.
    pub without_surfel: u64,
}

impl PixelCounts {
    fn add(mut self, o: PixelCounts) -> PixelCounts {
        self.labelled += o.labelled;
        self.classified += o.classified;
        self.single_view_correct += o.single_view_correct;
        self.fused_correct_classified += o.fused_correct_classified;
        self.classified_without_surfel += o.classified_without_surfel;
        self.fused_correct += o.fused_correct;
        self.without_surfel += o.without_surfel;
        self
    }
}

/// One frame's figures in the comparison.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrameComparison {
    /// The caller's index of the frame (`fuse`: its [`FrameReport::index`]).
    ///
    /// [`FrameReport::index`]: super::fuse::FrameReport::index
    pub index: usize,
    /// Its pixel counts.
    pub counts: PixelCounts,
    /// Single-view accuracy over its classified labelled pixels (`None` when there are none).
    pub single_view_accuracy: Option<f64>,
    /// Fused accuracy over the same pixels.
    pub fused_accuracy: Option<f64>,
}

/// The same-pixel comparison of single-view and fused classes (see the module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SamePixelComparison {
    /// Frames with labels compared.
    pub frames: usize,
    /// Pixel counts over all those frames.
    pub counts: PixelCounts,
    /// Single-view accuracy over the classified labelled pixels (pixel-weighted over frames).
    pub single_view_accuracy: Option<f64>,
    /// Fused accuracy over the same pixels; a pixel whose voxel has no surfel counts as wrong.
    pub fused_accuracy: Option<f64>,
    /// Mean over frames of each frame's single-view accuracy (frame-weighted, like `fuse`'s
    /// mean single-view accuracy).
    pub mean_frame_single_view_accuracy: Option<f64>,
    /// Mean over frames of each frame's fused accuracy on its classified pixels.
    pub mean_frame_fused_accuracy: Option<f64>,
    /// Single-view accuracy over all labelled pixels with a point, unclassified counted wrong.
    pub single_view_accuracy_all: Option<f64>,
    /// Fused accuracy over all labelled pixels with a point, no surfel counted wrong.
    pub fused_accuracy_all: Option<f64>,
    /// Per frame, in the order given.
    pub per_frame: Vec<FrameComparison>,
}

fn ratio(num: u64, den: u64) -> Option<f64> {
    (den > 0).then(|| num as f64 / den as f64)
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// Compare the tallied pixels of `frames` (caller's index, tally) with the fused classes of
/// `map` (normally the map after all of them were fused).
pub fn compare(map: &SurfelMap, frames: &[(usize, PixelTally)]) -> SamePixelComparison {
    let per_frame: Vec<FrameComparison> = frames
        .par_iter()
        .map(|(index, tally)| {
            let mut post = vec![0.0; map.class_count()];
            let mut c = PixelCounts::default();
            let mut last: Option<(u64, Option<usize>)> = None;
            for e in &tally.entries {
                let fused = match last {
                    Some((k, f)) if k == e.key => f,
                    _ => {
                        let f = (e.key != NO_VOXEL)
                            .then(|| map.find(VoxelKey::unpack(e.key)))
                            .flatten()
                            .map(|i| {
                                map.posterior(i, &mut post);
                                belief::argmax(&post).0
                            });
                        last = Some((e.key, f));
                        f
                    }
                };
                let n = e.pixels as u64;
                let fused_ok = fused == Some(e.truth as usize);
                c.labelled += n;
                c.fused_correct += n * fused_ok as u64;
                c.without_surfel += n * fused.is_none() as u64;
                if e.single_view != UNCLASSIFIED {
                    c.classified += n;
                    c.single_view_correct += n * (e.single_view == e.truth) as u64;
                    c.fused_correct_classified += n * fused_ok as u64;
                    c.classified_without_surfel += n * fused.is_none() as u64;
                }
            }
            FrameComparison {
                index: *index,
                counts: c,
                single_view_accuracy: ratio(c.single_view_correct, c.classified),
                fused_accuracy: ratio(c.fused_correct_classified, c.classified),
            }
        })
        .collect();
    let c = per_frame
        .iter()
        .fold(PixelCounts::default(), |a, f| a.add(f.counts));
    SamePixelComparison {
        frames: per_frame.len(),
        counts: c,
        single_view_accuracy: ratio(c.single_view_correct, c.classified),
        fused_accuracy: ratio(c.fused_correct_classified, c.classified),
        mean_frame_single_view_accuracy: mean(
            per_frame.iter().filter_map(|f| f.single_view_accuracy),
        ),
        mean_frame_fused_accuracy: mean(per_frame.iter().filter_map(|f| f.fused_accuracy)),
        single_view_accuracy_all: ratio(c.single_view_correct, c.labelled),
        fused_accuracy_all: ratio(c.fused_correct, c.labelled),
        per_frame,
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

    use super::*;
    use crate::classify::PosteriorImage;
    use crate::frame::RgbImage;
    use crate::map::record::FrameId;
    use crate::map::{integrate, MapConfig};
    use crate::reflectance::LightSource;

    /// One row of pixels: points in the optical frame (None = no depth), two-class posteriors
    /// (None = unclassified), labels.
    struct Row {
        id: FrameId,
        camera_to_base: Isometry3<f64>,
        points: Vec<Point3<f32>>,
        normals: Vec<Vector3<f32>>,
        posteriors: PosteriorImage,
        rgb: RgbImage,
        labels: Vec<u8>,
    }

    fn row(stamp: i64, shift_x_m: f64, px: &[(Option<f32>, Option<f32>, u8)]) -> Row {
        let w = px.len();
        let mut posteriors = PosteriorImage::unclassified(w, 1, 2);
        let mut points = Vec::new();
        for (i, &(x, p0, _)) in px.iter().enumerate() {
            points.push(x.map_or(Point3::new(f32::NAN, f32::NAN, f32::NAN), |x| {
                Point3::new(x, 0.0, 0.5)
            }));
            if let Some(p0) = p0 {
                posteriors.data[2 * i..2 * i + 2].copy_from_slice(&[p0, 1.0 - p0]);
            }
        }
        Row {
            id: FrameId::new("test", stamp),
            camera_to_base: Isometry3::from_parts(
                Translation3::new(shift_x_m, 0.0, 0.0),
                UnitQuaternion::identity(),
            ),
            normals: vec![Vector3::new(0.0, 0.0, -1.0); w],
            points,
            posteriors,
            rgb: RgbImage::new(w, 1),
            labels: px.iter().map(|p| p.2).collect(),
        }
    }

    impl Row {
        fn observation(&self) -> Observation<'_> {
            Observation {
                id: &self.id,
                camera_to_base: self.camera_to_base,
                points: &self.points,
                normals: &self.normals,
                posteriors: &self.posteriors,
                kd: None,
                rgb: &self.rgb,
                light: LightSource::at(0.05, 0.0, 0.0),
                pixel_quality: None,
            }
        }
    }

    /// Hand-worked: 1 cm cells, camera looking along z at 0.5 m, two classes.
    /// - A (at the origin): px0 x=0 (voxel 0) p=[.9,.1] label 0 → single-view right;
    ///   px1 x=1 mm (voxel 0) p=[.4,.6] label 0 → single-view wrong;
    ///   px2 x=2 cm (voxel 2) unclassified, label 1; px3 no depth, label 0 (not counted);
    ///   px4 x=3 cm label 255 (ignored).
    /// - B (at the origin): px0 x=0 (voxel 0) p=[.8,.2] label 0 → right;
    ///   px1 x=5 cm (voxel 5) p=[.3,.7] label 0 → wrong, and the only frame in voxel 5.
    /// - C (camera moved 1 cm along x): px0 x=1.1 cm → 2.1 cm in the root frame (voxel 2),
    ///   p=[.2,.8] label 1 → right; only the pose puts it into A's voxel 2.
    ///
    /// Voxel 0 fuses to class 0 (every frame there favours it), voxel 2 to class 1 (only C), voxel
    /// 5 to class 1 (only B). Classified pixels: A0 ✓✓, A1 ✗✓, B0 ✓✓, B1 ✗✗, C0 ✓✓ (single-view,
    /// fused): 3/5 and 4/5. All labelled with depth adds A2 (unclassified ✗, fused ✓): 3/6, 5/6.
    #[test]
    fn hand_worked_three_frames() {
        let a = row(
            1,
            0.0,
            &[
                (Some(0.0), Some(0.9), 0),
                (Some(0.001), Some(0.4), 0),
                (Some(0.02), None, 1),
                (None, Some(0.9), 0),
                (Some(0.03), Some(0.9), IGNORE_LABEL),
            ],
        );
        let b = row(
            2,
            0.0,
            &[(Some(0.0), Some(0.8), 0), (Some(0.05), Some(0.3), 0)],
        );
        let c = row(3, 0.01, &[(Some(0.011), Some(0.2), 1)]);
        let config = MapConfig::default();
        let mut map = SurfelMap::new(config, vec!["zero".into(), "one".into()]).unwrap();
        let mut tallies = Vec::new();
        for (j, f) in [&a, &b, &c].into_iter().enumerate() {
            let obs = f.observation();
            let record = integrate(&obs, config.cell_size_m, 2, &config.rule).unwrap();
            map.add_frame(record).unwrap();
            tallies.push((
                10 + j,
                PixelTally::of_observation(&obs, &f.labels, config.cell_size_m).unwrap(),
            ));
        }
        // voxel 0 (A0, A1, B0; A4 is fused too: its label is ignored, not its posterior),
        // voxel 2 (C0), voxel 3 (A4), voxel 5 (B1); A2 is unclassified, A3 has no point.
        assert_eq!(map.len(), 4);
        assert_eq!(tallies[0].1.labelled_pixels(), 3);
        assert_eq!(tallies[0].1.classified_pixels(), 2);

        let r = compare(&map, &tallies);
        assert_eq!(r.frames, 3);
        assert_eq!(
            r.counts,
            PixelCounts {
                labelled: 6,
                classified: 5,
                single_view_correct: 3,
                fused_correct_classified: 4,
                classified_without_surfel: 0,
                fused_correct: 5,
                without_surfel: 0,
            }
        );
        assert_eq!(r.single_view_accuracy, Some(0.6));
        assert_eq!(r.fused_accuracy, Some(0.8));
        assert_eq!(r.single_view_accuracy_all, Some(0.5));
        assert_eq!(r.fused_accuracy_all, Some(5.0 / 6.0));
        let idx: Vec<usize> = r.per_frame.iter().map(|f| f.index).collect();
        assert_eq!(idx, [10, 11, 12]);
        let fused: Vec<Option<f64>> = r.per_frame.iter().map(|f| f.fused_accuracy).collect();
        assert_eq!(fused, [Some(1.0), Some(0.5), Some(1.0)]);
        let sv: Vec<Option<f64>> = r.per_frame.iter().map(|f| f.single_view_accuracy).collect();
        assert_eq!(sv, [Some(0.5), Some(0.5), Some(1.0)]);
        assert!((r.mean_frame_single_view_accuracy.unwrap() - 2.0 / 3.0).abs() < 1e-12);
        assert!((r.mean_frame_fused_accuracy.unwrap() - 5.0 / 6.0).abs() < 1e-12);

        // Against a map without C, A2's voxel has no surfel: wrong for the map, and counted.
        let mut without_c = SurfelMap::new(config, vec!["zero".into(), "one".into()]).unwrap();
        for f in [&a, &b] {
            let record = integrate(&f.observation(), config.cell_size_m, 2, &config.rule).unwrap();
            without_c.add_frame(record).unwrap();
        }
        let r = compare(&without_c, &tallies[..2]);
        assert_eq!(r.counts.labelled, 5);
        assert_eq!(r.counts.without_surfel, 1);
        assert_eq!(r.counts.classified_without_surfel, 0);
        assert_eq!(r.fused_accuracy_all, Some(3.0 / 5.0));
        assert_eq!(r.fused_accuracy, Some(3.0 / 4.0));
    }

    /// On a synthetic striped plane seen from two views (20 % of 4×4 blocks wrong, a third of
    /// the pixels unclassified): the tallied comparison equals a pixel-by-pixel count, and the
    /// tally does not depend on the thread count.
    #[test]
    fn tally_equals_a_pixel_by_pixel_count() {
        use crate::frame::CameraIntrinsics;
        use crate::map::synthetic::SyntheticView;
        use crate::map::VoxelKey;
        let config = MapConfig::default();
        let mut map = SurfelMap::new(config, (0..4).map(|c| c.to_string()).collect()).unwrap();
        let mut frames = Vec::new();
        for n in 0..2 {
            let mut v = SyntheticView::new(
                FrameId::new("t", n),
                CameraIntrinsics::centred(96, 72, 100.0),
                Point3::new(0.05 * n as f64, 0.02, 0.6),
                Point3::origin(),
            );
            v.seed = n as u64 + 1;
            let mut f = v.render();
            for i in (0..f.truth.len()).filter(|i| i % 3 == 0) {
                f.posteriors.data[4 * i..4 * i + 4].fill(f32::NAN);
            }
            map.add_frame(
                integrate(&f.observation(), config.cell_size_m, 4, &config.rule).unwrap(),
            )
            .unwrap();
            frames.push(f);
        }
        let on = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    frames
                        .iter()
                        .enumerate()
                        .map(|(j, f)| {
                            let t = PixelTally::of_observation(
                                &f.observation(),
                                &f.truth,
                                config.cell_size_m,
                            )
                            .unwrap();
                            (j, t)
                        })
                        .collect::<Vec<_>>()
                })
        };
        let tallies = on(1);
        assert_eq!(tallies, on(3));
        let got = compare(&map, &tallies).counts;

        let mut want = PixelCounts::default();
        let mut post = vec![0.0; 4];
        for f in &frames {
            for (i, &truth) in f.truth.iter().enumerate() {
                let p = f.points[i];
                if truth == IGNORE_LABEL || !is_valid_point(&p) {
                    continue;
                }
                // the rule spelled out (same arithmetic: rotation matrix, then translation)
                let rot = f.camera_to_base.rotation.to_rotation_matrix().into_inner();
                let pb = Point3::from(
                    rot * p.coords.cast::<f64>() + f.camera_to_base.translation.vector,
                );
                let fused = VoxelKey::of(&pb, config.cell_size_m)
                    .and_then(|k| map.find(k))
                    .map(|s| {
                        map.posterior(s, &mut post);
                        belief::argmax(&post).0
                    });
                let ok = (fused == Some(truth as usize)) as u64;
                want.labelled += 1;
                want.fused_correct += ok;
                want.without_surfel += fused.is_none() as u64;
                if let Some((c, _)) = f.posteriors.argmax(i) {
                    want.classified += 1;
                    want.single_view_correct += (c == truth as usize) as u64;
                    want.fused_correct_classified += ok;
                    want.classified_without_surfel += fused.is_none() as u64;
                }
            }
        }
        assert_eq!(got, want);
        assert!(want.classified > 5000 && want.classified < want.labelled);
        assert!(want.fused_correct > want.single_view_correct);
    }

    #[test]
    fn labels_of_another_size_are_an_error() {
        let a = row(1, 0.0, &[(Some(0.0), Some(0.9), 0)]);
        let e = PixelTally::of_observation(&a.observation(), &[0, 0], 0.01).unwrap_err();
        assert!(e.to_string().contains("2 labels"), "{e}");
    }

    #[test]
    fn no_labels_no_figures() {
        let map = SurfelMap::new(MapConfig::default(), vec!["a".into()]).unwrap();
        let r = compare(&map, &[]);
        assert_eq!(r.frames, 0);
        assert_eq!(r.single_view_accuracy, None);
        assert_eq!(r.fused_accuracy_all, None);
        assert_eq!(r.mean_frame_fused_accuracy, None);
    }
}
