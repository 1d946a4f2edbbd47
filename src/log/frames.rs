//! The second pass over a log: streams the file again and assembles the frames of a [`SyncPlan`]
//! one at a time, decoding only the images the plan uses. A frame is handed out as soon as its
//! colour, depth (and label) images have been read, in plan order, so memory holds the MCAP
//! reader's current chunk plus the few frames whose partner image has not arrived yet — never the
//! whole log. [`read_frames`] collects everything for callers that want a `Vec`. A frame whose
//! plan has a [`super::sync::DepthRegistrationPlan`] gets its depth registered into the colour
//! camera here ([`crate::frame::registration`]; the ray tables are built once per pair of
//! cameras and transform, and reused while they stay the same), on a thread pool of its own:
//! the caller's rayon workers may all be waiting for the next frame.

use std::collections::{HashMap, VecDeque};
use std::path::Path;

use nalgebra::Isometry3;

use super::reader::{check_image_channel, open_messages, InspectionLog};
use super::sync::{PlannedFrame, SyncOptions, SyncPlan};
use super::topics::Topics;
use super::transport;
use crate::error::{Error, Result};
use crate::frame::{DepthImage, DepthRegistration, Frame, LabelImage, RgbImage};
use crate::robot::JointPositions;

/// One synchronised RGB-D frame with the robot state at its stamp.
#[derive(Debug, Clone, PartialEq)]
pub struct SyncedFrame {
    /// Position in the plan (0, 1, ...).
    pub index: usize,
    /// Colour stamp, ns.
    pub stamp_ns: i64,
    /// The images (depth registered to colour, metres) and the intrinsics from camera info.
    pub frame: Frame,
    /// Joint positions interpolated at the stamp.
    pub joints: JointPositions,
    /// Fastest joint speed around the stamp (rad/s or m/s).
    pub joint_speed: f64,
    /// t_depth − t_colour, ns.
    pub depth_offset_ns: i64,
    /// `base_to_world` from tf, when [`SyncOptions::base_frame`] was set and found.
    pub base_to_world: Option<Isometry3<f64>>,
}

#[derive(Default)]
struct Slot {
    rgb: Option<RgbImage>,
    depth: Option<DepthImage>,
    labels: Option<LabelImage>,
}

pub(crate) type MessageIter = Box<dyn Iterator<Item = Result<mcap::Message<'static>>>>;

/// Iterator over the frames of a plan (see the module documentation).
pub struct SyncedFrames {
    path: std::path::PathBuf,
    topics: Topics,
    messages: MessageIter,
    plan: Vec<PlannedFrame>,
    by_color: HashMap<usize, usize>,
    by_depth: HashMap<usize, Vec<usize>>,
    by_labels: HashMap<usize, usize>,
    slots: HashMap<usize, Slot>,
    ready: VecDeque<SyncedFrame>,
    next: usize,
    counts: [usize; 3],
    read: u64,
    failed: bool,
    registration: Option<DepthRegistration>,
    /// Threads of the registration: its own pool, since a caller's rayon workers may all be
    /// blocked waiting for the frames this iterator hands out (`surfmap fuse` does that).
    registration_pool: Option<rayon::ThreadPool>,
}

impl InspectionLog {
    /// Stream the frames of `plan` (made by [`InspectionLog::synchronise`] on this log). For a
    /// log read by a [`super::GrowingLog`] the stream starts at the first record holding one of
    /// the plan's images, otherwise at the start of the log.
    pub fn frames(&self, plan: &SyncPlan) -> Result<SyncedFrames> {
        let (messages, counts): (MessageIter, [usize; 3]) = match &self.positions {
            Some(p) => p.messages_for(self, plan),
            None => (
                Box::new(open_messages(&self.path, self.truncated_policy)?),
                [0; 3],
            ),
        };
        let mut by_color = HashMap::new();
        let mut by_depth: HashMap<usize, Vec<usize>> = HashMap::new();
        let mut by_labels = HashMap::new();
        for (i, f) in plan.frames.iter().enumerate() {
            by_color.insert(f.color_ordinal, i);
            by_depth.entry(f.depth_ordinal).or_default().push(i);
            if let Some(l) = f.labels_ordinal {
                by_labels.insert(l, i);
            }
        }
        Ok(SyncedFrames {
            path: self.path.clone(),
            topics: self.topics.clone(),
            messages,
            plan: plan.frames.clone(),
            by_color,
            by_depth,
            by_labels,
            slots: HashMap::new(),
            ready: VecDeque::new(),
            next: 0,
            counts,
            read: 0,
            failed: false,
            registration: None,
            registration_pool: None,
        })
    }
}

impl SyncedFrames {
    /// Number of frames the plan will yield in all.
    pub fn len(&self) -> usize {
        self.plan.len()
    }

    /// True when the plan has no frame.
    pub fn is_empty(&self) -> bool {
        self.plan.is_empty()
    }

    fn complete(&self, i: usize) -> bool {
        self.slots.get(&i).is_some_and(|s| {
            s.rgb.is_some()
                && s.depth.is_some()
                && (self.plan[i].labels_ordinal.is_none() || s.labels.is_some())
        })
    }

    fn emit_ready(&mut self) {
        while self.next < self.plan.len() && self.complete(self.next) {
            let s = self.slots.remove(&self.next).expect("complete slot");
            let p = &self.plan[self.next];
            self.ready.push_back(SyncedFrame {
                index: p.index,
                stamp_ns: p.stamp_ns,
                frame: Frame {
                    camera: p.camera,
                    rgb: s.rgb.expect("rgb"),
                    depth: s.depth.expect("depth"),
                    labels: s.labels,
                },
                joints: p.joints.clone(),
                joint_speed: p.joint_speed,
                depth_offset_ns: p.depth_offset_ns,
                base_to_world: p.base_to_world,
            });
            self.next += 1;
        }
    }

    fn step(&mut self) -> Result<bool> {
        let Some(m) = self.messages.next() else {
            return Ok(false);
        };
        let m = m?;
        self.read += 1;
        let topic = m.channel.topic.as_str();
        let which = if topic == self.topics.color {
            0
        } else if topic == self.topics.depth {
            1
        } else if topic == self.topics.labels {
            2
        } else {
            return Ok(true);
        };
        let ordinal = self.counts[which];
        self.counts[which] += 1;
        let targets: Vec<usize> = match which {
            0 => self.by_color.get(&ordinal).copied().into_iter().collect(),
            1 => self.by_depth.get(&ordinal).cloned().unwrap_or_default(),
            _ => self.by_labels.get(&ordinal).copied().into_iter().collect(),
        };
        if targets.is_empty() {
            return Ok(true);
        }
        let t = check_image_channel(&self.path, &m.channel, which != 2)?;
        let bad = |what: String| Error::Log {
            path: self.path.clone(),
            message: format!("topic '{topic}' message {ordinal}: {what}"),
        };
        let size = |w: usize, h: usize| {
            let p = &self.plan[targets[0]];
            let camera = match (&p.depth_registration, which) {
                (Some(r), 1) => &r.depth_camera,
                _ => &p.camera,
            };
            let want = (camera.width as usize, camera.height as usize);
            if (w, h) == want {
                Ok(())
            } else {
                Err(bad(format!(
                    "decodes as {w}x{h} pixels, but the first pass read {}x{} (did the file change?)",
                    want.0, want.1
                )))
            }
        };
        match which {
            0 => {
                let rgb = transport::decode_rgb(t, &m.data).map_err(bad)?;
                size(rgb.width, rgb.height)?;
                for i in targets {
                    self.slots.entry(i).or_default().rgb = Some(rgb.clone());
                }
            }
            1 => {
                let depth = transport::decode_depth(t, &m.data).map_err(bad)?;
                size(depth.width, depth.height)?;
                for i in targets {
                    let depth = match &self.plan[i].depth_registration {
                        None => depth.clone(),
                        Some(r) => {
                            let color = &self.plan[i].camera;
                            if self.registration_pool.is_none() {
                                self.registration_pool = Some(
                                    rayon::ThreadPoolBuilder::new()
                                        .num_threads(rayon::current_num_threads())
                                        .thread_name(|i| format!("surfmap-registration-{i}"))
                                        .build()
                                        .map_err(|e| bad(format!("registration threads: {e}")))?,
                                );
                            }
                            let pool = self.registration_pool.as_ref().expect("built above");
                            if !self.registration.as_ref().is_some_and(|g| {
                                g.is_for(&r.depth_camera, color, &r.depth_to_color)
                                    && g.model() == r.model
                            }) {
                                self.registration = Some(pool.install(|| {
                                    DepthRegistration::new(
                                        &r.depth_camera,
                                        color,
                                        &r.depth_to_color,
                                    )
                                    .with_model(r.model)
                                }));
                            }
                            let g = self.registration.as_ref().expect("built above");
                            pool.install(|| g.register(&depth)).map_err(bad)?
                        }
                    };
                    self.slots.entry(i).or_default().depth = Some(depth);
                }
            }
            _ => {
                let labels = transport::decode_labels(t, &m.data).map_err(bad)?;
                size(labels.width, labels.height)?;
                for i in targets {
                    self.slots.entry(i).or_default().labels = Some(labels.clone());
                }
            }
        }
        self.emit_ready();
        Ok(true)
    }
}

impl Iterator for SyncedFrames {
    type Item = Result<SyncedFrame>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        loop {
            if let Some(f) = self.ready.pop_front() {
                return Some(Ok(f));
            }
            if self.next >= self.plan.len() {
                return None;
            }
            match self.step() {
                Ok(true) => {}
                Ok(false) => {
                    self.failed = true;
                    return Some(Err(Error::Log {
                        path: self.path.clone(),
                        message: format!(
                            "the log ended before frame {} of {} was complete (did the file change?)",
                            self.next,
                            self.plan.len()
                        ),
                    }));
                }
                Err(e) => {
                    self.failed = true;
                    return Some(Err(e));
                }
            }
        }
    }
}

/// Read, synchronise and decode a whole log: the frames and the plan (with its dropped images).
pub fn read_frames(
    path: &Path,
    topics: &Topics,
    options: &SyncOptions,
) -> Result<(Vec<SyncedFrame>, SyncPlan)> {
    let log = InspectionLog::open(path, topics)?;
    let plan = log.synchronise(options)?;
    let frames = log.frames(&plan)?.collect::<Result<Vec<_>>>()?;
    Ok((frames, plan))
}
