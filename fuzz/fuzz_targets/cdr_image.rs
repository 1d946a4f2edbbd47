//! Fuzz the CDR decoder on every message type a log reader decodes, and the image conversions
//! (raw, and compressed colour and depth as the reader's two passes peek and decode them):
//! any bytes must give Ok or Err, never a panic, a hang or a huge allocation.
#![no_main]

use libfuzzer_sys::fuzz_target;
use surfmap::log::camera_info::CameraInfoMsg;
use surfmap::log::cdr::decode;
use surfmap::log::image::ImageMsg;
use surfmap::log::joint_state::JointStateMsg;
use surfmap::log::tf::TfMessage;
use surfmap::log::transport::{decode_depth, decode_rgb, peek, ImageRole, ImageTransport};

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
    let c = ImageTransport::Compressed;
    if peek(ImageRole::Color, c, data).is_ok() {
        let _ = decode_rgb(c, data);
    }
    if peek(ImageRole::Depth, c, data).is_ok() {
        let _ = decode_depth(c, data);
    }
    if let Ok(tf) = decode::<TfMessage>(data) {
        for t in &tf.transforms {
            let _ = t.isometry();
        }
    }
});
