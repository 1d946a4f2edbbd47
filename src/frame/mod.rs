//! One RGB-D observation: a linear 8-bit colour image, a registered z-depth image, camera
//! intrinsics (pinhole, with an optional lens distortion) and optional per-pixel class labels, and the frame folder that stores them on disk
//! (DESIGN.md, "Frame folder"). Inside the code depth is in metres along the optical axis of the
//! ROS optical frame (x right, y down, z forward); on disk it is 16-bit millimetres.

mod camera;
mod folder;
mod images;
pub mod lens;
pub mod registration;

pub use camera::{CameraIntrinsics, MAX_IMAGE_SIDE};
pub(crate) use images::{decode_png, write_png};
pub use images::{DepthImage, LabelImage, RgbImage, IGNORE_LABEL};
pub use lens::{LensDistortion, PixelRays};
pub use registration::{DepthRegistration, RegistrationModel};

/// One RGB-D observation, as read from a frame folder or decoded from a log.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Intrinsics of the colour camera (depth is registered to it).
    pub camera: CameraIntrinsics,
    /// Linear colour image.
    pub rgb: RgbImage,
    /// Z-depth in metres, registered pixel-for-pixel to `rgb`.
    pub depth: DepthImage,
    /// Optional ground-truth class index per pixel (255 = ignore).
    pub labels: Option<LabelImage>,
}

impl Frame {
    /// Image width in pixels.
    pub fn width(&self) -> usize {
        self.camera.width as usize
    }
    /// Image height in pixels.
    pub fn height(&self) -> usize {
        self.camera.height as usize
    }
}
