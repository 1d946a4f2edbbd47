//! The surfels the planner plans over: position and outward normal in the robot base frame
//! (metres), the current class belief (probabilities), and whether the map has observed it yet.
//! This is the planner's narrow view of the surface map (and of a prior structure's unobserved
//! surface): anything that can list its surfels this way can be planned over.

use nalgebra::{Point3, Vector3};

use super::belief::entropy_bits;

/// One surfel as the planner sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanSurfel {
    /// Centre in the robot base frame, metres.
    pub position: Point3<f64>,
    /// Unit outward normal in the robot base frame.
    pub normal: Vector3<f64>,
    /// Class probabilities (sum 1), in the classifier's class order.
    pub belief: Vec<f64>,
    /// True once the map holds at least one observation of it.
    pub observed: bool,
    /// At an edge of its surface ([`super::edges`]): the observation model's channel is looked
    /// up by it when the model measured edges apart ([`super::model::EdgeSamples`]).
    pub edge: bool,
}

impl PlanSurfel {
    /// An unobserved interior surfel with a uniform belief over `classes` classes.
    pub fn unobserved(position: Point3<f64>, normal: Vector3<f64>, classes: usize) -> Self {
        PlanSurfel {
            position,
            normal: normal.normalize(),
            belief: vec![1.0 / classes as f64; classes],
            observed: false,
            edge: false,
        }
    }

    /// Entropy of the belief, bits.
    pub fn entropy_bits(&self) -> f64 {
        entropy_bits(&self.belief)
    }

    /// The largest class probability.
    pub fn confidence(&self) -> f64 {
        self.belief.iter().cloned().fold(0.0, f64::max)
    }
}

/// A set of surfels to plan over, all with the same number of classes.
#[derive(Debug, Clone, Default)]
pub struct PlanningSurfels {
    /// The surfels.
    pub surfels: Vec<PlanSurfel>,
    /// Surfel side length, metres (used for the occlusion mesh and the coverage lookups).
    pub cell_m: f64,
}

impl PlanningSurfels {
    /// Number of surfels.
    pub fn len(&self) -> usize {
        self.surfels.len()
    }

    /// True if there is no surfel.
    pub fn is_empty(&self) -> bool {
        self.surfels.is_empty()
    }

    /// Number of classes (0 for an empty set).
    pub fn classes(&self) -> usize {
        self.surfels.first().map_or(0, |s| s.belief.len())
    }

    /// Mean class entropy, bits.
    pub fn mean_entropy_bits(&self) -> f64 {
        if self.surfels.is_empty() {
            return 0.0;
        }
        self.surfels.iter().map(|s| s.entropy_bits()).sum::<f64>() / self.len() as f64
    }
}
