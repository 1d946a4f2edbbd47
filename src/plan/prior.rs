//! The prior structure as surfels to plan over: every face of a structure under `maps/`
//! (a simulator scene) is sampled on a grid of `cell_m` (surfel centres at cell centres, normals
//! the faces' outward normals, base frame = the scene's world frame), each sample with its true
//! class from the face's layout. Until the map observes them these surfels are unobserved with a
//! uniform belief, so the planner is drawn to the parts of the structure not yet seen; the true
//! classes are used only to score a closed-loop run, never by the planner. Each surfel knows
//! whether it lies at an edge of its face ([`super::edges::face_edges`]), from the geometry alone.

use nalgebra::Point3;

use super::surfels::{PlanSurfel, PlanningSurfels};
use super::visibility::MeshOccluder;
use crate::error::{Error, Result};
use crate::sim::Scene;

/// Surfels of a structure and their true classes.
#[derive(Debug, Clone)]
pub struct PriorStructure {
    /// The surfels (unobserved, uniform beliefs).
    pub surfels: PlanningSurfels,
    /// True class of every surfel.
    pub truth: Vec<u8>,
    /// Face index (into `Scene::faces`) of every surfel.
    pub face: Vec<usize>,
}

/// Sample every face of `scene` at `cell_m` (see the module doc).
pub fn prior_from_scene(scene: &Scene, cell_m: f64) -> Result<PriorStructure> {
    if !(cell_m.is_finite() && cell_m >= 1e-3) {
        return Err(Error::InvalidInput(format!(
            "surfel size {cell_m} m must be at least 0.001"
        )));
    }
    let k = scene.class_names().len();
    let mut surfels = Vec::new();
    let mut truth = Vec::new();
    let mut face = Vec::new();
    for (fi, f) in scene.faces().iter().enumerate() {
        let nu = (f.size[0] / cell_m).round().max(1.0) as usize;
        let nv = (f.size[1] / cell_m).round().max(1.0) as usize;
        let (du, dv) = (f.size[0] / nu as f64, f.size[1] / nv as f64);
        for i in 0..nu {
            for j in 0..nv {
                let (u, v) = ((i as f64 + 0.5) * du, (j as f64 + 0.5) * dv);
                let p: Point3<f64> =
                    f.origin + f.u_axis.into_inner() * u + f.v_axis.into_inner() * v;
                surfels.push(PlanSurfel::unobserved(p, f.normal.into_inner(), k));
                truth.push(f.class_at_uv(u, v));
                face.push(fi);
            }
        }
    }
    let edges = super::edges::face_edges(&surfels, &face, cell_m);
    for (s, e) in surfels.iter_mut().zip(edges) {
        s.edge = e;
    }
    Ok(PriorStructure {
        surfels: PlanningSurfels { surfels, cell_m },
        truth,
        face,
    })
}

/// The scene's triangle mesh as an occluder.
pub fn occluder_of(scene: &Scene) -> MeshOccluder {
    MeshOccluder::from_mesh(scene.mesh().clone())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scene::SceneFile;

    #[test]
    fn a_quad_is_sampled_at_cell_centres_with_its_classes() {
        let file: SceneFile = serde_json::from_str(
            r#"{"name":"t","classes":["painted","timber","rusted","blasted"],
            "view":{"point":[0,0,0],"normal":[0,0,1]},
            "surfaces":[{"type":"quad","name":"q","origin":[0,0,0],"u":[0.1,0,0],"v":[0,0.05,0],
              "class":"painted","patches":[{"class":"rusted","rect":[0.0,0.0,0.05,0.05]}]}]}"#,
        )
        .unwrap();
        let scene = Scene::from_description(file).unwrap();
        let p = prior_from_scene(&scene, 0.01).unwrap();
        assert_eq!(p.surfels.len(), 50);
        assert!(p
            .surfels
            .surfels
            .iter()
            .all(|s| (s.normal.z - 1.0).abs() < 1e-12));
        let s0 = &p.surfels.surfels[0];
        assert!((s0.position - Point3::new(0.005, 0.005, 0.0)).norm() < 1e-12);
        let rusted = p.truth.iter().filter(|&&c| c == 2).count();
        assert_eq!(rusted, 25);
        // 10 × 5 grid: the 8 × 3 inside are interior, the 26 on the border are edges.
        assert_eq!(p.surfels.surfels.iter().filter(|s| s.edge).count(), 26);
        assert!(prior_from_scene(&scene, 0.0).is_err());
    }
}
