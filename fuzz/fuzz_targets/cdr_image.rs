//! Fuzz the CDR decoder on every message type a log reader decodes, and the image conversions:
//! any bytes must give Ok or Err, never a panic, a hang or a huge allocation.
#![no_main]

use libfuzzer_sys::fuzz_target;
use surfmap::log::camera_info::CameraInfoMsg;
use surfmap::log::cdr::decode;
use surfmap::log::image::ImageMsg;
use surfmap::log::joint_state::JointStateMsg;
use surfmap::log::tf::TfMessage;

fuzz_target!(|data: &[u8]| {
    if let Ok(img) = decode::<ImageMsg>(data) {
        let _ = img.to_rgb();
        let _ = img.to_depth();
        let _ = img.to_labels();
    }
    if let Ok(ci) = decode::<CameraInfoMsg>(data) {
        let _ = ci.intrinsics();
    }
    if let Ok(js) = decode::<JointStateMsg>(data) {
        let _ = js.positions();
    }
    if let Ok(tf) = decode::<TfMessage>(data) {
        for t in &tf.transforms {
            let _ = t.isometry();
        }
    }
});
