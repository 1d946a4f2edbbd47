//! The map as a ROS 2 log: a rosbag2-compatible MCAP file (written by [`crate::log::LogWriter`])
//! that RViz (`ros2 bag play`), Foxglove and the rosbags / mcap-ros2-support readers open, with
//!
//! - `/surfmap/surfels`: one `sensor_msgs/msg/PointCloud2` of every surfel, in the table order of
//!   [`super::surfel_table`], with the PLY's per-surfel values as fields: `x y z` (metres, map
//!   frame), `normal_x normal_y normal_z`, `rgb` (the class colour, PCL's packed float), `label`
//!   (uint8 class index), `confidence` (max posterior), `prob_<class>` per class, `entropy`
//!   (nats), `observations` (uint32, frames), `area` (m²), `kd_r kd_g kd_b` (mean K_d, NaN if
//!   none), `incidence` (best, degrees) and, with the per-surfel BRDF fit, `brdf_rs brdf_rd
//!   brdf_nx brdf_ny` (NaN where not fitted);
//! - `/surfmap/frame_poses`: one `geometry_msgs/msg/PoseArray` of the fused frames' camera
//!   (optical frame) poses in stamp order.
//!
//! Both are stamped with the latest fused frame's time and framed in the map's frame (the URDF
//! root link, or the tf world frame of `fuse --world-frame`), which `fuse` records in each run's
//! provenance as `map_frame`. Both topics are offered latched (transient local), so a viewer
//! that subscribes after `ros2 bag play` started still gets them.

use std::path::Path;

use super::brdf::MapBrdf;
use super::table::SurfelRow;
use crate::error::{Error, Result};
use crate::log::header::{Header, Time};
use crate::log::point_cloud::{packed_rgb, CloudLayout, FieldType, PointValue};
use crate::log::pose_array::{PoseArrayMsg, PoseMsg};
use crate::log::{schema, LogWriter, Topics};
use crate::map::SurfelMap;

/// Topic of the surfel cloud.
pub const SURFELS_TOPIC: &str = "/surfmap/surfels";
/// Topic of the fused frames' camera poses.
pub const FRAME_POSES_TOPIC: &str = "/surfmap/frame_poses";
/// The map's frame: the `map_frame` its runs recorded ([`crate::map::map_frame`]). An error
/// when no run recorded one (maps fused before it was recorded) or when runs disagree.
pub fn map_frame(map: &SurfelMap) -> std::result::Result<String, String> {
    match map.recorded_frames().as_slice() {
        [one] => Ok(one.to_string()),
        [] => Err(
            "the map does not record its frame (fused by an older surfmap); \
                   give --frame-id (the URDF root link, e.g. base_link)"
                .into(),
        ),
        many => Err(format!(
            "the map's runs were fused in different frames ({}); give --frame-id",
            many.join(", ")
        )),
    }
}

/// The cloud's fields for `classes`, with or without the BRDF fit's.
fn layout(classes: &[String], brdf: bool) -> (CloudLayout, Vec<String>) {
    let mut names: Vec<(String, FieldType)> =
        ["x", "y", "z", "normal_x", "normal_y", "normal_z", "rgb"]
            .iter()
            .map(|n| (n.to_string(), FieldType::F32))
            .collect();
    names.push(("label".into(), FieldType::U8));
    names.push(("confidence".into(), FieldType::F32));
    for c in classes {
        names.push((
            format!("prob_{}", super::ply::property_name(c)),
            FieldType::F32,
        ));
    }
    names.push(("entropy".into(), FieldType::F32));
    names.push(("observations".into(), FieldType::U32));
    for n in ["area", "kd_r", "kd_g", "kd_b", "incidence"] {
        names.push((n.into(), FieldType::F32));
    }
    if brdf {
        for n in ["brdf_rs", "brdf_rd", "brdf_nx", "brdf_ny"] {
            names.push((n.into(), FieldType::F32));
        }
    }
    let layout = CloudLayout::new(names.iter().map(|(n, t)| (n.as_str(), *t)));
    (layout, names.into_iter().map(|(n, _)| n).collect())
}

/// What [`write()`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct RosLogSummary {
    /// Points in the cloud.
    pub points: usize,
    /// Bytes per point.
    pub point_step: u32,
    /// Camera poses written.
    pub frame_poses: usize,
    /// The frame of both messages.
    pub frame_id: String,
    /// Their stamp, nanoseconds.
    pub stamp_ns: i64,
}

/// Write the map's surfel cloud and frame poses to the MCAP log `path` (atomically), framed in
/// `frame_id`. `rows` is [`super::surfel_table`] of `map`; `brdf` its fit, if any.
pub fn write(
    path: &Path,
    map: &SurfelMap,
    rows: &[SurfelRow],
    brdf: Option<&MapBrdf>,
    frame_id: &str,
) -> Result<RosLogSummary> {
    if let Some(b) = brdf {
        if b.fits.len() != rows.len() {
            return Err(Error::InvalidInput(format!(
                "MCAP export: {} BRDF fits for {} surfels",
                b.fits.len(),
                rows.len()
            )));
        }
    }
    let classes = map.classes();
    let (layout, _) = layout(classes, brdf.is_some());
    let colours = crate::classify::palette::class_colours(classes);
    let mut data = Vec::with_capacity(rows.len() * layout.point_step() as usize);
    let mut values = Vec::with_capacity(layout.fields().len());
    let mut dense = true;
    for (i, r) in rows.iter().enumerate() {
        values.clear();
        for v in r.position.iter().chain(&r.normal) {
            values.push(PointValue::F32(*v as f32));
        }
        dense &= r.position.iter().all(|v| v.is_finite());
        let colour = colours.get(r.label as usize).copied().unwrap_or([0, 0, 0]);
        values.push(PointValue::F32(packed_rgb(colour)));
        values.push(PointValue::U8(r.label));
        values.push(PointValue::F32(r.confidence as f32));
        values.extend(r.probabilities.iter().map(|p| PointValue::F32(*p as f32)));
        values.push(PointValue::F32(r.entropy as f32));
        values.push(PointValue::U32(r.observations));
        for v in [r.area_m2, r.kd[0], r.kd[1], r.kd[2], r.best_incidence_deg] {
            values.push(PointValue::F32(v as f32));
        }
        if let Some(b) = brdf {
            let p = b.fits[i].fit.map_or([f64::NAN; 4], |f| {
                [f.params.rs, f.params.rd, f.params.nx, f.params.ny]
            });
            values.extend(p.iter().map(|v| PointValue::F32(*v as f32)));
        }
        layout.push_point(&values, &mut data);
    }
    let mut frames: Vec<_> = map.frames().iter().collect();
    frames.sort_by(|a, b| (a.id.stamp_ns, &a.id.source).cmp(&(b.id.stamp_ns, &b.id.source)));
    let stamp_ns = frames.last().map_or(0, |f| f.id.stamp_ns);
    let header = Header {
        stamp: Time::from_nanos(stamp_ns),
        frame_id: frame_id.to_string(),
    };
    let cloud = layout.message(header.clone(), data, dense);
    let poses = PoseArrayMsg {
        header,
        poses: frames
            .iter()
            .map(|f| PoseMsg::from_isometry(&f.camera_to_base))
            .collect(),
    };
    let mut w = LogWriter::create(path, &Topics::default())?;
    w.latch(SURFELS_TOPIC);
    w.latch(FRAME_POSES_TOPIC);
    w.write_message(SURFELS_TOPIC, schema::POINT_CLOUD2, stamp_ns, &cloud)?;
    w.write_message(FRAME_POSES_TOPIC, schema::POSE_ARRAY, stamp_ns, &poses)?;
    w.finish()?;
    Ok(RosLogSummary {
        points: rows.len(),
        point_step: layout.point_step(),
        frame_poses: poses.poses.len(),
        frame_id: frame_id.to_string(),
        stamp_ns,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_has_one_probability_field_per_class() {
        let classes = vec!["painted steel".to_string(), "timber".to_string()];
        let (l, names) = layout(&classes, false);
        assert!(names.contains(&"prob_painted_steel".to_string()));
        assert!(names.contains(&"prob_timber".to_string()));
        assert_eq!(l.fields().len(), names.len());
        // 7 floats, label (1 byte, then padding), confidence, 2 probabilities, entropy,
        // observations, 5 floats: 7·4 + 4 + 4 + 8 + 4 + 4 + 20.
        assert_eq!(l.point_step(), 72);
        let (lb, nb) = layout(&classes, true);
        assert_eq!(nb.len(), names.len() + 4);
        assert_eq!(lb.point_step(), 72 + 16);
    }
}
