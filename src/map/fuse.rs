//! Fusing a logged inspection run into a map: the log's synchronised frames (colour, registered
//! depth, joint states at the image stamp), the camera pose by forward kinematics from the URDF
//! root to the camera link (`camera_to_base`; composed with the base's tf pose when a world frame
//! is asked for), the single-view core unchanged (`single_view::analyse`: points, PCA normals,
//! K_d, SVM posteriors) and [`integrate`](super::integrate()) per frame. The log is read
//! and decoded on one thread while a few frames at a time are analysed in parallel (rayon, which
//! also runs each frame's pixels in parallel); the frame records are added in log order, so the
//! map does not depend on the thread count. Frames with label images (simulated logs) are also
//! tallied per pixel, and once the whole log is fused their pixels are compared with the final
//! map ([`super::same_pixel`]). [`fuse_log`] is [`sync_options`], reading and synchronising the
//! log, and [`fuse_plan`], which fuses the frames of a given plan (the whole log's, or the part
//! of a recording in progress that is decided, [`super::follow`]).

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

use rayon::prelude::*;

use serde::Serialize;

use super::integrate::{integrate, Observation};
use super::record::{FrameId, FrameRecord};
use super::same_pixel::{self, PixelTally, SamePixelComparison};
use super::{MapSummary, RunInfo, SurfelMap};
use crate::classify::Classifier;
use crate::classify::PredictionMode;
use crate::error::{Error, Result};
use crate::frame::IGNORE_LABEL;
use crate::log::{
    ImageSource, InspectionLog, SyncOptions, SyncPlan, SyncedFrame, Topics, TruncatedLog,
    Truncation,
};
use crate::reflectance::LightSource;
use crate::robot::{Chain, RobotModel};
use crate::single_view::{SingleView, SingleViewAnalyser};

/// How to read and fuse a log.
#[derive(Debug, Clone, Default)]
pub struct FuseOptions {
    /// Topic names.
    pub topics: Topics,
    /// Synchronisation tolerances (the chain's joints are added to the required joints).
    pub sync: SyncOptions,
    /// Name of the run (frame sources); default: the log's file name.
    pub run_name: Option<String>,
    /// What to do with a log whose last file was cut before it was closed.
    pub truncated: TruncatedLog,
    /// Analyse the frames one after another (each still parallel per pixel) instead of a few at
    /// once: the classifier's lookup grid ([`crate::classify::grid`]) then fills its cache in
    /// log order, so two runs on the same number of threads give the same beliefs bit for bit
    /// (a frame's pixels are split by the pool's size; a few frames at once, the beliefs agree
    /// within the grid's bound, the order of the fills varying).
    pub frames_in_order: bool,
}

/// Statistics of one fused frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameReport {
    /// Position of the frame among the run's planned frames (synchronised, in stamp order:
    /// 0, 1, ...). For [`fuse_log`] its index in the log's [`SyncPlan`]; when following a
    /// recording ([`super::follow`]), among all the frames planned while it was followed, the
    /// frames of files deleted in the meantime (rosbag2's `--max-bag-files`) counted too, so
    /// that it is unique and increases over the run (and is `fuse_log`'s of the finished log
    /// when no file was deleted). A planned frame dropped as `nothing_classified` has no
    /// report but keeps its index: the indices of the fused frames may have gaps.
    pub index: usize,
    /// Colour stamp, ns.
    pub stamp_ns: i64,
    /// Pixels with a posterior.
    pub pixels_classified: u32,
    /// Pixels fused.
    pub pixels_fused: u32,
    /// Surfels the frame touched.
    pub surfels: usize,
    /// Mean max posterior of the classified pixels.
    pub mean_pixel_confidence: f64,
    /// Single-view accuracy against the log's label images, when it has them.
    pub single_view_accuracy: Option<f64>,
    /// Time to analyse and integrate the frame, ms.
    pub millis: f64,
}

/// What fusing one log did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FuseReport {
    /// The run name.
    pub run: String,
    /// Where and how the colour images were read (topic, raw or compressed, lossy).
    pub color_source: ImageSource,
    /// Where and how the depth images were read.
    pub depth_source: ImageSource,
    /// Colour images in the log.
    pub color_images: usize,
    /// Frames fused.
    pub frames_used: usize,
    /// Planned frames whose depth, in another optical frame than colour, was registered to
    /// colour ([`crate::frame::registration`]); absent from the JSON when 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub registered_depth_frames: usize,
    /// Images not fused, by reason (the log's synchronisation reasons, and
    /// `nothing_classified` for frames without a single fused pixel).
    pub frames_dropped: BTreeMap<String, usize>,
    /// Per fused frame.
    pub frames: Vec<FrameReport>,
    /// Mean single-view accuracy over the frames with labels.
    pub mean_single_view_accuracy: Option<f64>,
    /// The single-view and the fused class of the same labelled pixels, the fused class taken
    /// from the final map (`None` when no fused frame has labels).
    pub same_pixel: Option<SamePixelComparison>,
    /// The map afterwards.
    pub summary: MapSummary,
    /// Where the log's last file was cut before it was closed (absent from the JSON for a
    /// whole log).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truncated: Option<Truncation>,
    /// Wall time, s.
    pub seconds: f64,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// Everything that does not change from frame to frame.
pub struct FuseInputs<'a> {
    /// The robot.
    pub robot: &'a RobotModel,
    /// The camera's optical-frame link in the URDF.
    pub camera_frame: &'a str,
    /// The classifier.
    pub classifier: &'a Classifier,
    /// The light, optical frame.
    pub light: &'a LightSource,
}

/// The run a log is fused as: its name in the map and the map's frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FuseRun {
    /// The run name ([`run_name`]).
    pub name: String,
    /// The frame the map is in: `options.sync.world_frame` when the base pose is looked up in
    /// tf, else the URDF root.
    pub map_frame: String,
    /// [`FuseOptions::frames_in_order`].
    pub frames_in_order: bool,
}

impl FuseRun {
    /// The run of the log at `path` fused with `inputs` and `options`.
    pub fn new(path: &Path, inputs: &FuseInputs<'_>, options: &FuseOptions) -> FuseRun {
        let map_frame = match &options.sync.base_frame {
            Some(_) => options.sync.world_frame.clone(),
            None => inputs.robot.root.clone(),
        };
        FuseRun {
            name: run_name(path, options),
            map_frame,
            frames_in_order: options.frames_in_order,
        }
    }
}

/// The run name of the log at `path`: `options.run_name`, else the log's file (or folder) name.
pub fn run_name(path: &Path, options: &FuseOptions) -> String {
    options.run_name.clone().unwrap_or_else(|| {
        path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    })
}

/// The synchronisation options of a fusion: `options.sync` with the joints of the camera's
/// chain added to the required joints.
pub fn sync_options(chain: &Chain, options: &FuseOptions) -> SyncOptions {
    let mut sync = options.sync.clone();
    let mut needed: Vec<String> = sync.joints.take().unwrap_or_default();
    needed.extend(chain.variable_names().iter().cloned());
    needed.sort();
    needed.dedup();
    sync.joints = Some(needed);
    sync
}

/// Fail unless the log at `path` can be fused into `map` as `run`: the model's classes must be
/// the map's, and the map's frame `run.map_frame`.
pub fn check_map(
    map: &SurfelMap,
    path: &Path,
    inputs: &FuseInputs<'_>,
    run: &FuseRun,
) -> Result<()> {
    let model = inputs.classifier.model();
    if model.classes != map.classes() {
        return Err(Error::Model(format!(
            "the model's classes {:?} differ from the map's {:?}",
            model.classes,
            map.classes()
        )));
    }
    if let Some(why) = map.frame_conflict(&run.map_frame) {
        return Err(Error::InvalidInput(format!(
            "cannot fuse {} into this map: {why}",
            path.display()
        )));
    }
    Ok(())
}

/// What fusing the frames of one [`SyncPlan`] did ([`fuse_plan`]), or of several plans of one
/// run added up ([`PlanFused::add`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlanFused {
    /// Colour images of the plan (frames and dropped images).
    pub color_images: usize,
    /// Frames fused.
    pub frames_used: usize,
    /// Planned frames whose depth was registered to colour.
    pub registered_depth_frames: usize,
    /// Images not fused, by reason: the plan's, and `nothing_classified`.
    pub frames_dropped: BTreeMap<String, usize>,
    /// Per fused frame, in plan order.
    pub frames: Vec<FrameReport>,
    /// The labelled pixels of the fused frames with labels, by plan index, for
    /// [`same_pixel::compare`] against the final map.
    pub tallies: Vec<(usize, PixelTally)>,
}

impl PlanFused {
    /// Add what fusing a later plan of the same run did (its frames after these).
    pub fn add(&mut self, later: PlanFused) {
        self.color_images += later.color_images;
        self.frames_used += later.frames_used;
        self.registered_depth_frames += later.registered_depth_frames;
        for (k, v) in later.frames_dropped {
            *self.frames_dropped.entry(k).or_default() += v;
        }
        self.frames.extend(later.frames);
        self.tallies.extend(later.tallies);
    }

    /// The report of the run `run` fused from `log` into `map` (the map afterwards: the
    /// same-pixel comparison is against it), started at `start`, `truncated` where the log was
    /// cut; [`fuse_log`]'s, and [`super::follow`]'s of its batches added up.
    pub(crate) fn report(
        self,
        map: &SurfelMap,
        run: String,
        log: &InspectionLog,
        truncated: Option<Truncation>,
        start: Instant,
    ) -> FuseReport {
        let accuracies: Vec<f64> = self
            .frames
            .iter()
            .filter_map(|r| r.single_view_accuracy)
            .collect();
        let tallies = &self.tallies;
        let same_pixel = (!tallies.is_empty()).then(|| same_pixel::compare(map, tallies));
        FuseReport {
            run,
            color_source: log.color_source(),
            depth_source: log.depth_source(),
            color_images: self.color_images,
            frames_used: self.frames_used,
            registered_depth_frames: self.registered_depth_frames,
            frames_dropped: self.frames_dropped,
            mean_single_view_accuracy: (!accuracies.is_empty())
                .then(|| accuracies.iter().sum::<f64>() / accuracies.len() as f64),
            same_pixel,
            frames: self.frames,
            summary: map.summary(),
            truncated,
            seconds: start.elapsed().as_secs_f64(),
        }
    }
}

/// Fuse every usable frame of the log at `path` into `map`. `on_frame(report, total)` is called
/// after each frame (in the order the frames finish, which is not always the log's order).
/// Fails, leaving `map` unchanged, when the model's classes or the map's frame are not the
/// run's ([`check_map`]), the log cannot be read, or it has no usable frame.
pub fn fuse_log(
    map: &mut SurfelMap,
    path: &Path,
    inputs: &FuseInputs<'_>,
    options: &FuseOptions,
    on_frame: impl FnMut(&FrameReport, usize) + Send,
) -> Result<FuseReport> {
    let start = Instant::now();
    let run = FuseRun::new(path, inputs, options);
    check_map(map, path, inputs, &run)?;
    let chain = inputs.robot.chain(inputs.camera_frame)?;
    let log = InspectionLog::open_with(path, &options.topics, options.truncated)?;
    let sync = sync_options(&chain, options);
    let plan = log.synchronise(&sync)?;
    let color_images = plan.frames.len() + plan.dropped.len();
    if plan.frames.is_empty() {
        let dropped = plan.report().dropped_by_reason;
        return Err(no_usable_frame(path, &log, &plan, color_images, &dropped));
    }
    let prepared = prepare_plan(map, path, &log, &plan, &run, inputs, on_frame)?;
    if prepared.fused.frames.is_empty() {
        let dropped = &prepared.fused.frames_dropped;
        return Err(no_usable_frame(path, &log, &plan, color_images, dropped));
    }
    let fused = prepared.apply(map)?;
    let truncated = log.truncated.clone();
    Ok(fused.report(map, run.name, &log, truncated, start))
}

/// The error of the log at `path` when no frame of it could be fused: when `plan` (the log's)
/// has no frame because the depth could not be registered, what registration lacks
/// ([`SyncPlan::unregistered_depth_error`]); else its `color_images` colour images and why
/// each was `dropped`.
pub(crate) fn no_usable_frame(
    path: &Path,
    log: &InspectionLog,
    plan: &SyncPlan,
    color_images: usize,
    dropped: &BTreeMap<String, usize>,
) -> Error {
    if let Some(message) = plan.unregistered_depth_error(&log.topics) {
        return Error::Log {
            path: path.to_path_buf(),
            message,
        };
    }
    let why: Vec<String> = dropped.iter().map(|(k, v)| format!("{k} {v}")).collect();
    Error::Log {
        path: path.to_path_buf(),
        message: format!(
            "no usable frame ({color_images} colour images; dropped: {})",
            if why.is_empty() {
                "none".to_string()
            } else {
                why.join(", ")
            }
        ),
    }
}

/// Fuse the frames of `plan` (made by [`InspectionLog::synchronise`] of `log`, the log at
/// `path`, with [`sync_options`], or a part of such a plan) into `map` as `run`: FK, the
/// single-view core and integration per frame, the records added in plan order, the run's
/// counts and provenance in the map updated (its fused and dropped frames added to those it
/// has). A plan without a fused frame only adds its dropped images. `on_frame(report, total)`
/// is called after each frame, `total` being the plan's frames. On an error `map` is
/// unchanged: everything that can fail (reading, analysing, integrating every frame, checking
/// the records against the map) is done before the map changes, without copying it (a copy of
/// the demo's map took 14 ms, and a copy grows with the map while a batch does not;
/// benches/README.md, `follow_batch`).
/// Call [`check_map`] first.
pub fn fuse_plan(
    map: &mut SurfelMap,
    path: &Path,
    log: &InspectionLog,
    plan: &SyncPlan,
    run: &FuseRun,
    inputs: &FuseInputs<'_>,
    on_frame: impl FnMut(&FrameReport, usize) + Send,
) -> Result<PlanFused> {
    prepare_plan(map, path, log, plan, run, inputs, on_frame)?.apply(map)
}

/// What fusing a plan adds to a map, made without changing it ([`prepare_plan`]).
struct PreparedPlan {
    /// The frames to add, in plan order.
    records: Vec<FrameRecord>,
    /// The run's counts and provenance with the plan's added.
    info: RunInfo,
    /// What the plan's frames did.
    fused: PlanFused,
}

impl PreparedPlan {
    /// Add the frames and the run's information to `map` (the map `prepare_plan` saw): all of
    /// them, or on an error none ([`SurfelMap::add_frames`]).
    fn apply(self, map: &mut SurfelMap) -> Result<PlanFused> {
        map.add_frames(self.records)?;
        map.set_run_info(self.info);
        Ok(self.fused)
    }
}

/// The frames of `plan` fused for `map` ([`fuse_plan`]), without changing it.
fn prepare_plan(
    map: &SurfelMap,
    path: &Path,
    log: &InspectionLog,
    plan: &SyncPlan,
    run: &FuseRun,
    inputs: &FuseInputs<'_>,
    mut on_frame: impl FnMut(&FrameReport, usize) + Send,
) -> Result<PreparedPlan> {
    let model = inputs.classifier.model();
    let chain = inputs.robot.chain(inputs.camera_frame)?;
    let mut dropped: BTreeMap<String, usize> = plan.report().dropped_by_reason;
    let total = plan.frames.len();
    let registered_depth_frames = plan.registered_depth_frames();
    let cell_size_m = map.config().cell_size_m;
    let classes = map.class_count();
    let rule = map.config().rule;
    // One frame: FK, the single-view core, integration and its statistics.
    type Processed = (FrameRecord, FrameReport, Option<PixelTally>);
    // each worker analyses its frames into the buffers of its previous frame
    let buffers = || (SingleViewAnalyser::default(), SingleView::empty());
    let process = |(analyser, view): &mut (SingleViewAnalyser, SingleView),
                   synced: SyncedFrame|
     -> Result<Processed> {
        let t0 = Instant::now();
        let mut camera_to_base = chain.forward(&synced.joints)?;
        if let Some(b) = synced.base_to_world {
            camera_to_base = b * camera_to_base;
        }
        analyser.analyse_into(
            &synced.frame,
            Some(inputs.light),
            inputs.classifier,
            PredictionMode::Lookup,
            view,
        )?;
        let view = &*view;
        let id = FrameId::new(run.name.clone(), synced.stamp_ns);
        let s = &view.samples;
        let obs = Observation {
            id: &id,
            camera_to_base,
            points: &s.cloud.points,
            normals: &s.normals.normals,
            posteriors: &view.posteriors,
            kd: s.kd.as_ref(),
            rgb: &synced.frame.rgb,
            light: *inputs.light,
            pixel_quality: None,
        };
        let record = integrate(&obs, cell_size_m, classes, &rule)?;
        let tally = match &synced.frame.labels {
            Some(l) => Some(PixelTally::of_observation(&obs, &l.data, cell_size_m)?),
            None => None,
        };
        let (mut conf, mut n, mut right, mut labelled) = (0.0, 0usize, 0usize, 0usize);
        for i in 0..view.posteriors.width * view.posteriors.height {
            if let Some((c, p)) = view.posteriors.argmax(i) {
                conf += p as f64;
                n += 1;
                if let Some(l) = &synced.frame.labels {
                    if l.data[i] != IGNORE_LABEL {
                        labelled += 1;
                        right += (l.data[i] as usize == c) as usize;
                    }
                }
            }
        }
        let report = FrameReport {
            index: synced.index,
            stamp_ns: synced.stamp_ns,
            pixels_classified: record.stats.pixels_classified,
            pixels_fused: record.stats.pixels_fused,
            surfels: record.len(),
            mean_pixel_confidence: if n > 0 { conf / n as f64 } else { 0.0 },
            single_view_accuracy: (labelled > 0).then(|| right as f64 / labelled as f64),
            millis: t0.elapsed().as_secs_f64() * 1e3,
        };
        Ok((record, report, tally))
    };
    // Frames are decoded on this thread and analysed a few at a time (rayon: the frames and
    // the pixels inside each share the pool), or one after another with `frames_in_order`; the
    // records are added in log order afterwards, so the surfels, records and contributions are
    // those of a frame-by-frame run, bit for bit, and the beliefs too with `frames_in_order`
    // (otherwise within the lookup grid's bound: its cache fills in the order frames reach it).
    let in_flight = rayon::current_num_threads().max(1) + 1;
    let on_frame = Mutex::new(&mut on_frame);
    let (read_error, mut done) = std::thread::scope(|scope| -> Result<_> {
        let (tx, rx) = std::sync::mpsc::sync_channel::<SyncedFrame>(in_flight);
        let workers = scope.spawn(|| {
            let one = |buffers: &mut _, synced: SyncedFrame| {
                let index = synced.index;
                let out = process(buffers, synced);
                if let Ok((_, report, _)) = &out {
                    let mut f = on_frame.lock().unwrap_or_else(|e| e.into_inner());
                    (*f)(report, total);
                }
                (index, out)
            };
            if run.frames_in_order {
                let mut scratch = buffers();
                rx.into_iter()
                    .map(|synced| one(&mut scratch, synced))
                    .collect::<Vec<_>>()
            } else {
                rx.into_iter()
                    .par_bridge()
                    .map_init(buffers, one)
                    .collect::<Vec<_>>()
            }
        });
        let mut read_error = None;
        for synced in log.frames(plan)? {
            match synced {
                Ok(f) => {
                    if tx.send(f).is_err() {
                        break; // the workers stopped (a panic, reported below)
                    }
                }
                Err(e) => {
                    read_error = Some(e);
                    break;
                }
            }
        }
        drop(tx);
        let done = workers
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        Ok((read_error, done))
    })?;
    done.sort_by_key(|d| d.0);
    let mut records = Vec::with_capacity(done.len());
    let mut reports = Vec::with_capacity(done.len());
    let mut tallies = Vec::new();
    for (_, out) in done {
        let (record, report, tally) = out?;
        if record.is_empty() {
            *dropped.entry("nothing_classified".into()).or_default() += 1;
        } else {
            records.push(record);
            if let Some(t) = tally {
                tallies.push((report.index, t));
            }
            reports.push(report);
        }
    }
    if let Some(e) = read_error {
        return Err(e);
    }
    let mut info = map
        .runs()
        .iter()
        .find(|r| r.source == run.name)
        .cloned()
        .unwrap_or_else(|| RunInfo {
            source: run.name.clone(),
            ..Default::default()
        });
    info.frames_used += reports.len() as u32;
    for (k, v) in &dropped {
        *info.frames_dropped.entry(k.clone()).or_default() += *v as u32;
    }
    info.provenance
        .insert("log".into(), path.display().to_string());
    info.provenance
        .insert("feature".into(), model.feature.to_string());
    info.provenance
        .insert("camera_frame".into(), inputs.camera_frame.to_string());
    info.provenance.insert(
        super::map_frame::MAP_FRAME_KEY.into(),
        run.map_frame.clone(),
    );
    info.provenance.insert(
        "light_position_m".into(),
        format!("{:?}", inputs.light.position_m.as_slice()),
    );
    if let Some(t) = &log.truncated {
        info.provenance.insert("truncated".into(), t.describe());
    }
    info.provenance
        .insert("surfmap_version".into(), env!("CARGO_PKG_VERSION").into());
    if let Ok(t) = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH) {
        info.provenance
            .insert("fused_at_unix_s".into(), t.as_secs().to_string());
    }
    Ok(PreparedPlan {
        records,
        info,
        fused: PlanFused {
            color_images: plan.frames.len() + plan.dropped.len(),
            frames_used: reports.len(),
            registered_depth_frames,
            frames_dropped: dropped,
            frames: reports,
            tallies,
        },
    })
}
