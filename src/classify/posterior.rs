//! Per-pixel class posteriors: for every pixel a probability per class that sums to 1, or NaN
//! everywhere for a pixel that could not be classified (no depth, saturated, grazing light).

/// Class posteriors for every pixel of an image, row-major, `classes` values per pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct PosteriorImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Number of classes.
    pub classes: usize,
    /// `width × height × classes` probabilities; NaN for unclassified pixels.
    pub data: Vec<f32>,
}

impl PosteriorImage {
    /// An image with every pixel unclassified.
    pub fn unclassified(width: usize, height: usize, classes: usize) -> Self {
        PosteriorImage {
            width,
            height,
            classes,
            data: vec![f32::NAN; width * height * classes],
        }
    }
    /// Make this a `width × height` image of `classes` with every pixel unclassified, reusing
    /// the allocation.
    pub fn reset(&mut self, width: usize, height: usize, classes: usize) {
        use rayon::prelude::*;
        (self.width, self.height, self.classes) = (width, height, classes);
        let n = width * height * classes;
        self.data.truncate(n);
        self.data.par_iter_mut().for_each(|v| *v = f32::NAN);
        self.data.resize(n, f32::NAN);
    }
    /// Posterior of pixel index `i`, `None` if unclassified.
    #[inline]
    pub fn get(&self, i: usize) -> Option<&[f32]> {
        let p = &self.data[i * self.classes..(i + 1) * self.classes];
        p[0].is_finite().then_some(p)
    }
    /// The most probable class of pixel `i` and its probability.
    pub fn argmax(&self, i: usize) -> Option<(usize, f32)> {
        let p = self.get(i)?;
        p.iter()
            .copied()
            .enumerate()
            .fold(None, |best: Option<(usize, f32)>, (k, v)| match best {
                Some((_, bv)) if bv >= v => best,
                _ => Some((k, v)),
            })
    }
}
