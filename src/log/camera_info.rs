//! `sensor_msgs/msg/CameraInfo`: image size, the 3×3 intrinsic matrix K (row-major, pixels), the
//! distortion coefficients D and model, and its conversion to [`CameraIntrinsics`]
//! (fx = `K[0]`, cx = `K[2]`, fy = `K[4]`, cy = `K[5]`; D of `plumb_bob` or
//! `rational_polynomial` as the lens model, [`crate::frame::lens`]). The images are the raw,
//! distorted ones (K, not the rectified P): back-projection undoes the distortion per pixel.

use serde::{Deserialize, Serialize};

use super::header::{Header, Time};
use crate::frame::{CameraIntrinsics, LensDistortion};

/// `sensor_msgs/msg/RegionOfInterest`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RegionOfInterest {
    /// Left column.
    pub x_offset: u32,
    /// Top row.
    pub y_offset: u32,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Whether the ROI is to be rectified.
    pub do_rectify: bool,
}

/// `sensor_msgs/msg/CameraInfo`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraInfoMsg {
    /// Stamp and frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Distortion model name (`plumb_bob`, ...).
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// Intrinsic matrix, row-major.
    pub k: [f64; 9],
    /// Rectification rotation, row-major.
    pub r: [f64; 9],
    /// Projection matrix, row-major 3×4.
    pub p: [f64; 12],
    /// Horizontal binning.
    pub binning_x: u32,
    /// Vertical binning.
    pub binning_y: u32,
    /// Region of interest.
    pub roi: RegionOfInterest,
}

impl CameraInfoMsg {
    /// Intrinsics with the lens distortion of `distortion_model` and `D` (validated: positive
    /// focal lengths, sane size, a supported model, a lens that does not fold over the image).
    pub fn intrinsics(&self) -> Result<CameraIntrinsics, String> {
        let distortion = LensDistortion::from_ros(&self.distortion_model, &self.d)
            .map_err(|m| format!("camera info: {m}"))?;
        let c = CameraIntrinsics {
            width: self.width,
            height: self.height,
            fx: self.k[0],
            fy: self.k[4],
            cx: self.k[2],
            cy: self.k[5],
            distortion,
        };
        c.validate().map_err(|m| format!("camera info: {m}"))?;
        Ok(c)
    }

    /// True when `other` describes the same camera (size, K, distortion model and D), whatever
    /// its header: its intrinsics are then the same.
    pub fn same_camera(&self, other: &CameraInfoMsg) -> bool {
        self.width == other.width
            && self.height == other.height
            && self.k == other.k
            && self.distortion_model == other.distortion_model
            && self.d == other.d
    }

    /// True when any distortion coefficient is non-zero (the images are then not pinhole).
    pub fn is_distorted(&self) -> bool {
        self.d.iter().any(|&v| v != 0.0)
    }

    /// The camera info of `camera`, its lens distortion included.
    pub fn from_intrinsics(camera: &CameraIntrinsics, stamp: Time, frame_id: &str) -> Self {
        let (fx, fy, cx, cy) = (camera.fx, camera.fy, camera.cx, camera.cy);
        let (model, d) = camera.distortion.to_ros();
        CameraInfoMsg {
            header: Header {
                stamp,
                frame_id: frame_id.to_string(),
            },
            height: camera.height,
            width: camera.width,
            distortion_model: model.into(),
            d,
            k: [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
            binning_x: 0,
            binning_y: 0,
            roi: RegionOfInterest::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intrinsics_round_trip_through_cdr() {
        let cam = CameraIntrinsics {
            width: 640,
            height: 480,
            fx: 615.0,
            fy: 616.5,
            cx: 320.2,
            cy: 241.0,
            distortion: LensDistortion::NONE,
        };
        let m = CameraInfoMsg::from_intrinsics(
            &cam,
            Time { sec: 3, nanosec: 4 },
            "camera_color_optical_frame",
        );
        let b = super::super::cdr::encode(&m).unwrap();
        let back: CameraInfoMsg = super::super::cdr::decode(&b).unwrap();
        assert_eq!(back, m);
        assert_eq!(back.intrinsics().unwrap(), cam);
        let mut bad = m.clone();
        bad.k[0] = 0.0;
        assert!(bad.intrinsics().unwrap_err().contains("fx"));
        // the lens distortion goes through D and back
        let lens = cam.with_distortion(LensDistortion::plumb_bob([0.09, -0.2, 0.001, 0.0, 0.1]));
        let m = CameraInfoMsg::from_intrinsics(&lens, Time { sec: 3, nanosec: 4 }, "c");
        assert_eq!(m.distortion_model, "plumb_bob");
        assert_eq!(m.d, vec![0.09, -0.2, 0.001, 0.0, 0.1]);
        assert_eq!(m.intrinsics().unwrap(), lens);
        let mut later = m.clone();
        later.header.stamp = Time { sec: 9, nanosec: 0 };
        assert!(later.same_camera(&m));
        later.d[0] = 0.08;
        assert!(!later.same_camera(&m));
        let mut fisheye = m.clone();
        fisheye.distortion_model = "equidistant".into();
        fisheye.d = vec![0.1, 0.0, 0.0, 0.0];
        let e = fisheye.intrinsics().unwrap_err();
        assert!(
            e.starts_with("camera info: distortion model \"equidistant\""),
            "{e}"
        );
    }
}
