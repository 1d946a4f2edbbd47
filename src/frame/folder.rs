//! Reading and writing frame folders (`rgb.png`, `depth.png`, `camera.json`, optional
//! `labels.png`), with the size checks that tie the files together.

use std::path::Path;

use super::{CameraIntrinsics, DepthImage, Frame, LabelImage, RgbImage};
use crate::error::{Error, Result};

impl Frame {
    /// Read a frame folder. Every error names the offending file.
    pub fn read(dir: &Path) -> Result<Frame> {
        if !dir.is_dir() {
            return Err(Error::invalid_file(
                dir,
                "not a frame folder (no such directory)",
            ));
        }
        let cam_path = dir.join("camera.json");
        let camera = CameraIntrinsics::read(&cam_path)?;
        let rgb_path = dir.join("rgb.png");
        let rgb = RgbImage::read_png(&rgb_path)?;
        let (w, h) = (camera.width as usize, camera.height as usize);
        if (rgb.width, rgb.height) != (w, h) {
            return Err(Error::invalid_file(
                &rgb_path,
                format!(
                    "image is {}x{} but camera.json says {w}x{h}",
                    rgb.width, rgb.height
                ),
            ));
        }
        let depth_path = dir.join("depth.png");
        let depth = DepthImage::read_png(&depth_path)?;
        if (depth.width, depth.height) != (w, h) {
            return Err(Error::invalid_file(
                &depth_path,
                format!(
                    "depth is {}x{} but rgb.png is {w}x{h}; depth must be registered to colour",
                    depth.width, depth.height
                ),
            ));
        }
        let labels_path = dir.join("labels.png");
        let labels = if labels_path.exists() {
            let l = LabelImage::read_png(&labels_path)?;
            if (l.width, l.height) != (w, h) {
                return Err(Error::invalid_file(
                    &labels_path,
                    format!("labels are {}x{} but rgb.png is {w}x{h}", l.width, l.height),
                ));
            }
            Some(l)
        } else {
            None
        };
        Ok(Frame {
            camera,
            rgb,
            depth,
            labels,
        })
    }

    /// Write the frame into folder `dir` (created if missing); each file is written atomically.
    /// A frame without labels removes a `labels.png` an earlier frame left in `dir`, which
    /// [`Frame::read`] would otherwise give as this frame's.
    pub fn write(&self, dir: &Path) -> Result<()> {
        self.check_sizes()?;
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        self.camera.write(&dir.join("camera.json"))?;
        self.rgb.write_png(&dir.join("rgb.png"))?;
        self.depth.write_png(&dir.join("depth.png"))?;
        let labels_path = dir.join("labels.png");
        match &self.labels {
            Some(l) => l.write_png(&labels_path)?,
            None if labels_path.is_file() => {
                std::fs::remove_file(&labels_path).map_err(|e| Error::io(&labels_path, e))?
            }
            None => {}
        }
        Ok(())
    }

    /// Check that all images match the camera size.
    pub fn check_sizes(&self) -> Result<()> {
        let (w, h) = (self.width(), self.height());
        let ok = (self.rgb.width, self.rgb.height) == (w, h)
            && self.rgb.data.len() == 3 * w * h
            && (self.depth.width, self.depth.height) == (w, h)
            && self.depth.data.len() == w * h
            && self
                .labels
                .as_ref()
                .is_none_or(|l| (l.width, l.height) == (w, h) && l.data.len() == w * h);
        if ok {
            Ok(())
        } else {
            Err(Error::InvalidInput(format!(
                "frame images do not match the camera size {w}x{h}"
            )))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> Frame {
        let camera = CameraIntrinsics::centred(5, 4, 10.0);
        let mut rgb = RgbImage::new(5, 4);
        for (i, b) in rgb.data.iter_mut().enumerate() {
            *b = (i * 7 % 256) as u8;
        }
        let mut depth = DepthImage::new(5, 4);
        for (i, z) in depth.data.iter_mut().enumerate() {
            *z = if i == 3 { 0.0 } else { 0.5 + i as f32 * 0.001 };
        }
        let mut labels = LabelImage::new(5, 4);
        labels.data[0] = 2;
        Frame {
            camera,
            rgb,
            depth,
            labels: Some(labels),
        }
    }

    #[test]
    fn round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let f = tiny();
        f.write(dir.path()).unwrap();
        let g = Frame::read(dir.path()).unwrap();
        assert_eq!(f.rgb, g.rgb);
        assert_eq!(f.labels, g.labels);
        assert_eq!(f.camera, g.camera);
        for (a, b) in f.depth.data.iter().zip(&g.depth.data) {
            assert!((a - b).abs() < 1e-6, "{a} vs {b}");
        }
        assert_eq!(g.depth.get(3, 0), None);
    }

    #[test]
    fn a_frame_without_labels_leaves_no_earlier_labels() {
        let dir = tempfile::tempdir().unwrap();
        tiny().write(dir.path()).unwrap();
        let unlabelled = Frame {
            labels: None,
            ..tiny()
        };
        unlabelled.write(dir.path()).unwrap();
        assert_eq!(Frame::read(dir.path()).unwrap().labels, None);
    }

    #[test]
    fn size_mismatch_names_file() {
        let dir = tempfile::tempdir().unwrap();
        let f = tiny();
        f.write(dir.path()).unwrap();
        DepthImage::new(4, 4)
            .write_png(&dir.path().join("depth.png"))
            .unwrap();
        let e = Frame::read(dir.path()).unwrap_err().to_string();
        assert!(e.contains("depth.png") && e.contains("registered"), "{e}");
    }

    #[test]
    fn eight_bit_depth_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let f = tiny();
        f.write(dir.path()).unwrap();
        LabelImage::new(5, 4)
            .write_png(&dir.path().join("depth.png"))
            .unwrap();
        let e = Frame::read(dir.path()).unwrap_err().to_string();
        assert!(e.contains("depth.png") && e.contains("16-bit"), "{e}");
    }
}
