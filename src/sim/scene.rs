//! Structure descriptions for the simulator and the planner (`maps/*.json`, format in
//! `maps/README.md`): rectangular faces (quads, and the six faces of boxes) in the structure's
//! world frame (metres; for sweeps the robot base frame), each of one surface type, with patches
//! (rectangles or polygons in the face's own coordinates) of other types on them. The faces become
//! one parry3d triangle mesh; rays, nearest-point queries, the class at a point and the area per
//! class are answered here in f64 nalgebra, converting to parry's f32 glam only at the mesh.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use nalgebra::{Point3, Rotation3, Unit, Vector3};
use parry3d::query::Ray;
use parry3d::shape::{CompositeShapeRef, TriMesh};
use serde::{Deserialize, Serialize};

use super::material::{Material, MaterialOverride, CLASS_NAMES};
use super::rng::{hash3, mix64};
use crate::error::{Error, Result};

/// A patch of one surface type on a face, in the face's coordinates (metres from the face origin
/// along its u and v edges). Later patches of a face are painted over earlier ones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PatchSpec {
    /// Class name of the patch.
    pub class: String,
    /// Axis-aligned rectangle `[u0, v0, u1, v1]` in face coordinates, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rect: Option<[f64; 4]>,
    /// Simple polygon `[[u, v], ...]` in face coordinates, metres (even-odd rule).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub polygon: Option<Vec<[f64; 2]>>,
}

/// One entry of a scene file's `surfaces` list.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum SurfaceSpec {
    /// A rectangle: corner `origin` and two perpendicular edge vectors `u`, `v` (metres); its
    /// front normal is u × v (both sides are visible).
    Quad {
        /// Unique name.
        name: String,
        /// Corner of the rectangle, world frame, metres.
        origin: [f64; 3],
        /// First edge vector, metres.
        u: [f64; 3],
        /// Second edge vector, metres, perpendicular to `u`.
        v: [f64; 3],
        /// Class name of the face.
        class: String,
        /// Patches of other classes on the face.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        patches: Vec<PatchSpec>,
    },
    /// A box: centre, full size along its own x, y, z, and a URDF-convention roll-pitch-yaw
    /// rotation in degrees. Its faces are named `+x, -x, +y, -y, +z, -z` (outward normals).
    Box {
        /// Unique name.
        name: String,
        /// Centre, world frame, metres.
        center: [f64; 3],
        /// Full edge lengths along the box's x, y, z, metres.
        size: [f64; 3],
        /// Roll, pitch, yaw in degrees (R = Rz(yaw) Ry(pitch) Rx(roll)).
        #[serde(default)]
        rotation_rpy_deg: [f64; 3],
        /// Class name of every face not listed otherwise.
        class: String,
        /// Patches per face name (`"+x"`, ...), in that face's coordinates.
        #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
        faces: BTreeMap<String, Vec<PatchSpec>>,
    },
}

impl SurfaceSpec {
    fn name(&self) -> &str {
        match self {
            SurfaceSpec::Quad { name, .. } | SurfaceSpec::Box { name, .. } => name,
        }
    }
}

/// Where a camera is placed by default: looking at `point` whose surface normal is `normal`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewTarget {
    /// The point looked at, world frame, metres.
    pub point: [f64; 3],
    /// Outward surface normal at `point` (the side the camera is on).
    pub normal: [f64; 3],
    /// Direction the camera moves towards when tilted (projected perpendicular to `normal`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tilt_towards: Option<[f64; 3]>,
    /// World "up", so that image rows run downwards along −up where possible (default +z).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub up: Option<[f64; 3]>,
}

/// The whole scene file as written under `maps/`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Name of the scene.
    pub name: String,
    /// Class names; must be exactly `["painted", "timber", "rusted", "blasted"]`.
    pub classes: Vec<String>,
    /// Seed of the procedural textures (the look of the structure, not the sensor noise).
    #[serde(default)]
    pub texture_seed: u64,
    /// Material overrides per class name.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub materials: BTreeMap<String, MaterialOverride>,
    /// The default camera target.
    pub view: ViewTarget,
    /// The surfaces.
    pub surfaces: Vec<SurfaceSpec>,
}

/// The shape of a patch on its face.
#[derive(Debug, Clone, PartialEq)]
pub enum PatchShape {
    /// `[u0, v0, u1, v1]` with u0 < u1, v0 < v1.
    Rect([f64; 4]),
    /// A simple polygon of (u, v) vertices.
    Polygon(Vec<[f64; 2]>),
}

impl PatchShape {
    /// Whether face point (u, v) is inside.
    #[inline]
    pub fn contains(&self, u: f64, v: f64) -> bool {
        match self {
            PatchShape::Rect([u0, v0, u1, v1]) => u >= *u0 && u <= *u1 && v >= *v0 && v <= *v1,
            PatchShape::Polygon(p) => {
                let mut inside = false;
                let mut j = p.len() - 1;
                for i in 0..p.len() {
                    let (a, b) = (p[i], p[j]);
                    if (a[1] > v) != (b[1] > v) {
                        let x = a[0] + (v - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
                        if u < x {
                            inside = !inside;
                        }
                    }
                    j = i;
                }
                inside
            }
        }
    }

    fn bounds(&self) -> [f64; 4] {
        match self {
            PatchShape::Rect(r) => *r,
            PatchShape::Polygon(p) => {
                p.iter()
                    .fold([f64::MAX, f64::MAX, f64::MIN, f64::MIN], |b, q| {
                        [
                            b[0].min(q[0]),
                            b[1].min(q[1]),
                            b[2].max(q[0]),
                            b[3].max(q[1]),
                        ]
                    })
            }
        }
    }
}

/// A patch of class `class` on a face.
#[derive(Debug, Clone, PartialEq)]
pub struct Patch {
    /// Class id.
    pub class: u8,
    /// Where it is on the face.
    pub shape: PatchShape,
}

/// One rectangular face of the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Face {
    /// `"<surface>"` for a quad, `"<surface>/+x"` etc. for a box face.
    pub name: String,
    /// Index of the surface in the scene file's `surfaces` list.
    pub surface: usize,
    /// Corner, world frame, metres.
    pub origin: Point3<f64>,
    /// Unit direction of the u edge.
    pub u_axis: Unit<Vector3<f64>>,
    /// Unit direction of the v edge.
    pub v_axis: Unit<Vector3<f64>>,
    /// Front normal u × v.
    pub normal: Unit<Vector3<f64>>,
    /// Edge lengths along u and v, metres.
    pub size: [f64; 2],
    /// Class id of the face outside its patches.
    pub class: u8,
    /// Patches, later ones on top.
    pub patches: Vec<Patch>,
    /// Seed of this face's texture (from the scene seed and the face name).
    pub texture_seed: u64,
}

impl Face {
    /// Face coordinates (u, v) metres of a world point (projected onto the face plane).
    #[inline]
    pub fn uv(&self, p: &Point3<f64>) -> [f64; 2] {
        let d = p - self.origin;
        [d.dot(&self.u_axis), d.dot(&self.v_axis)]
    }

    /// Class id at face coordinates (u, v).
    #[inline]
    pub fn class_at_uv(&self, u: f64, v: f64) -> u8 {
        self.patches
            .iter()
            .rev()
            .find(|p| p.shape.contains(u, v))
            .map_or(self.class, |p| p.class)
    }

    /// Area of the face, m².
    pub fn area(&self) -> f64 {
        self.size[0] * self.size[1]
    }
}

/// A ray hit on the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the (normalised) ray direction, metres.
    pub distance: f64,
    /// The hit point, world frame.
    pub point: Point3<f64>,
    /// Unit surface normal at the hit, turned to face the ray's origin.
    pub normal: Unit<Vector3<f64>>,
    /// Class id at the hit.
    pub class: u8,
    /// Index of the hit face in [`Scene::faces`].
    pub surface: usize,
    /// Face coordinates (u, v) metres of the hit.
    pub uv: [f64; 2],
}

/// The surface point nearest to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NearestSurface {
    /// The nearest surface point, world frame.
    pub point: Point3<f64>,
    /// Distance from the query point, metres.
    pub distance: f64,
    /// Class id there.
    pub class: u8,
    /// Index of the face in [`Scene::faces`].
    pub surface: usize,
}

/// A sample of the scene's surface: the centre of a small grid cell on a face.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceSample {
    /// Cell centre, world frame, metres.
    pub point: Point3<f64>,
    /// Front normal of the face (u × v; a plane is seen from both sides).
    pub normal: Unit<Vector3<f64>>,
    /// Class id at the cell centre.
    pub class: u8,
    /// Index of the face in [`Scene::faces`].
    pub surface: usize,
    /// Area of the cell, m².
    pub area_m2: f64,
}

/// A loaded scene: faces, materials and the ray-casting mesh.
#[derive(Clone)]
pub struct Scene {
    description: SceneFile,
    classes: Vec<String>,
    materials: Vec<Material>,
    faces: Vec<Face>,
    mesh: TriMesh,
    triangle_face: Vec<u32>,
    class_areas: Vec<f64>,
}

impl std::fmt::Debug for Scene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scene")
            .field("name", &self.description.name)
            .field("faces", &self.faces.len())
            .finish()
    }
}

#[inline]
fn to_glam(p: &Vector3<f64>) -> parry3d::math::Vector {
    parry3d::math::Vector::new(p.x as f32, p.y as f32, p.z as f32)
}

fn vec3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

fn finite3(a: &[f64; 3]) -> bool {
    a.iter().all(|x| x.is_finite())
}

fn name_hash(s: &str) -> u64 {
    // FNV-1a: stable across runs and platforms
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

/// Sampling step of the per-class area computation, metres (at most 4000 samples a side).
pub const AREA_SAMPLE_STEP_M: f64 = 0.002;

impl Scene {
    /// Read and check a scene file; every error names the file and the offending surface.
    pub fn load(path: &Path) -> Result<Scene> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let file: SceneFile = serde_json::from_str(&text)
            .map_err(|e| Error::invalid_file(path, format!("invalid scene description: {e}")))?;
        Scene::build(file).map_err(|m| Error::invalid_file(path, m))
    }

    /// Build a scene from an in-memory description.
    pub fn from_description(file: SceneFile) -> Result<Scene> {
        Scene::build(file).map_err(|m| Error::InvalidInput(format!("scene: {m}")))
    }

    fn build(file: SceneFile) -> std::result::Result<Scene, String> {
        if file
            .classes
            .iter()
            .map(String::as_str)
            .ne(CLASS_NAMES.iter().copied())
        {
            return Err(format!(
                "\"classes\" must be exactly {CLASS_NAMES:?} (the fixed class order), found {:?}",
                file.classes
            ));
        }
        let classes: Vec<String> = file.classes.clone();
        let class_id = |name: &str, what: &str| -> std::result::Result<u8, String> {
            classes
                .iter()
                .position(|c| c == name)
                .map(|i| i as u8)
                .ok_or_else(|| {
                    format!("{what}: unknown class \"{name}\" (classes are {classes:?})")
                })
        };
        let mut materials = Vec::new();
        for c in &classes {
            let base = Material::default_for(c).expect("fixed class list");
            let m = match file.materials.get(c) {
                Some(o) => base.with(o),
                None => base,
            };
            m.validate().map_err(|e| format!("material \"{c}\": {e}"))?;
            materials.push(m);
        }
        for k in file.materials.keys() {
            class_id(k, "materials")?;
        }
        for (what, v) in [
            ("view.point", file.view.point),
            ("view.normal", file.view.normal),
        ] {
            if !finite3(&v) {
                return Err(format!("{what} must be three finite numbers"));
            }
        }
        if vec3(file.view.normal).norm() < 1e-9 {
            return Err("view.normal must not be zero".into());
        }
        if file.surfaces.is_empty() {
            return Err("\"surfaces\" is empty: a scene needs at least one surface".into());
        }
        let mut names = BTreeSet::new();
        let mut faces = Vec::new();
        for (si, s) in file.surfaces.iter().enumerate() {
            let sname = s.name();
            if !names.insert(sname.to_string()) {
                return Err(format!("surface name \"{sname}\" is used twice"));
            }
            let what = format!("surface \"{sname}\"");
            let patches_of = |list: &[PatchSpec],
                              fwhat: &str|
             -> std::result::Result<Vec<Patch>, String> {
                list.iter()
                    .enumerate()
                    .map(|(pi, p)| {
                        let pw = format!("{fwhat} patch {pi}");
                        let class = class_id(&p.class, &pw)?;
                        let shape = match (&p.rect, &p.polygon) {
                            (Some(r), None) => {
                                if !r.iter().all(|x| x.is_finite()) || r[0] >= r[2] || r[1] >= r[3] {
                                    return Err(format!("{pw}: rect {r:?} must be [u0, v0, u1, v1] with u0 < u1, v0 < v1"));
                                }
                                PatchShape::Rect(*r)
                            }
                            (None, Some(poly)) => {
                                if poly.len() < 3 || !poly.iter().flatten().all(|x| x.is_finite()) {
                                    return Err(format!("{pw}: polygon needs at least 3 finite [u, v] points"));
                                }
                                PatchShape::Polygon(poly.clone())
                            }
                            _ => return Err(format!("{pw}: give exactly one of \"rect\" or \"polygon\"")),
                        };
                        Ok(Patch { class, shape })
                    })
                    .collect()
            };
            match s {
                SurfaceSpec::Quad {
                    origin,
                    u,
                    v,
                    class,
                    patches,
                    ..
                } => {
                    if !(finite3(origin) && finite3(u) && finite3(v)) {
                        return Err(format!("{what}: origin, u and v must be finite"));
                    }
                    let (uu, vv) = (vec3(*u), vec3(*v));
                    let (lu, lv) = (uu.norm(), vv.norm());
                    if lu < 1e-6 || lv < 1e-6 {
                        return Err(format!("{what}: edges u and v must be longer than 1 µm"));
                    }
                    if (uu.dot(&vv) / (lu * lv)).abs() > 1e-6 {
                        return Err(format!(
                            "{what}: edges u and v must be perpendicular (a rectangle)"
                        ));
                    }
                    let face = make_face(
                        sname.to_string(),
                        si,
                        Point3::from(vec3(*origin)),
                        uu,
                        vv,
                        class_id(class, &what)?,
                        patches_of(patches, &what)?,
                        file.texture_seed,
                    );
                    faces.push(face);
                }
                SurfaceSpec::Box {
                    center,
                    size,
                    rotation_rpy_deg,
                    class,
                    faces: fp,
                    ..
                } => {
                    if !(finite3(center) && finite3(size) && finite3(rotation_rpy_deg)) {
                        return Err(format!("{what}: center, size and rotation must be finite"));
                    }
                    if size.iter().any(|&x| x < 1e-6) {
                        return Err(format!("{what}: size {size:?} must be positive"));
                    }
                    let base = class_id(class, &what)?;
                    for k in fp.keys() {
                        if !BOX_FACES.iter().any(|(n, ..)| n == k) {
                            return Err(format!(
                                "{what}: unknown face \"{k}\" (faces are +x, -x, +y, -y, +z, -z)"
                            ));
                        }
                    }
                    let r = Rotation3::from_euler_angles(
                        rotation_rpy_deg[0].to_radians(),
                        rotation_rpy_deg[1].to_radians(),
                        rotation_rpy_deg[2].to_radians(),
                    );
                    let h = vec3(*size) * 0.5;
                    let c = vec3(*center);
                    let axis = |i: usize| -> Vector3<f64> { r * Vector3::ith(i, 1.0) };
                    for (fname, n_axis, n_sign, ua, va) in BOX_FACES {
                        // corner: +h along the normal side, −h along u and v
                        let corner = c + axis(n_axis) * (n_sign * h[n_axis])
                            - axis(ua) * h[ua]
                            - axis(va) * h[va];
                        let uu = axis(ua) * size[ua];
                        let vv = axis(va) * size[va];
                        let fw = format!("{what} face {fname}");
                        let patches = match fp.get(fname) {
                            Some(l) => patches_of(l, &fw)?,
                            None => Vec::new(),
                        };
                        faces.push(make_face(
                            format!("{sname}/{fname}"),
                            si,
                            Point3::from(corner),
                            uu,
                            vv,
                            base,
                            patches,
                            file.texture_seed,
                        ));
                    }
                }
            }
        }
        for f in &faces {
            for (pi, p) in f.patches.iter().enumerate() {
                let b = p.shape.bounds();
                if b[2] < 0.0 || b[3] < 0.0 || b[0] > f.size[0] || b[1] > f.size[1] {
                    return Err(format!(
                        "face \"{}\" patch {pi} lies outside the face (0..{:.3} × 0..{:.3} m)",
                        f.name, f.size[0], f.size[1]
                    ));
                }
            }
        }
        let mut vertices = Vec::with_capacity(faces.len() * 4);
        let mut indices = Vec::with_capacity(faces.len() * 2);
        let mut triangle_face = Vec::with_capacity(faces.len() * 2);
        for (fi, f) in faces.iter().enumerate() {
            let o = f.origin.coords;
            let du = f.u_axis.into_inner() * f.size[0];
            let dv = f.v_axis.into_inner() * f.size[1];
            let b = vertices.len() as u32;
            for p in [o, o + du, o + du + dv, o + dv] {
                vertices.push(to_glam(&p));
            }
            indices.push([b, b + 1, b + 2]);
            indices.push([b, b + 2, b + 3]);
            triangle_face.extend([fi as u32, fi as u32]);
        }
        let mesh = TriMesh::new(vertices, indices)
            .map_err(|e| format!("cannot build the triangle mesh: {e:?}"))?;
        let class_areas = class_areas_of(&faces, classes.len());
        Ok(Scene {
            description: file,
            classes,
            materials,
            faces,
            mesh,
            triangle_face,
            class_areas,
        })
    }

    /// The description this scene was built from (with any overrides applied), for truth files.
    pub fn description(&self) -> &SceneFile {
        &self.description
    }

    /// The scene's name.
    pub fn name(&self) -> &str {
        &self.description.name
    }

    /// Class names; the index is the class id.
    pub fn class_names(&self) -> &[String] {
        &self.classes
    }

    /// Material of class `class`.
    pub fn material(&self, class: u8) -> &Material {
        &self.materials[class as usize]
    }

    /// All faces.
    pub fn faces(&self) -> &[Face] {
        &self.faces
    }

    /// The triangle mesh of all faces (two triangles per face), world frame.
    pub fn mesh(&self) -> &TriMesh {
        &self.mesh
    }

    /// Index into [`Scene::faces`] of mesh triangle `triangle`.
    pub fn face_of_triangle(&self, triangle: u32) -> usize {
        self.triangle_face[triangle as usize] as usize
    }

    /// The default camera target.
    pub fn view(&self) -> &ViewTarget {
        &self.description.view
    }

    /// Surface area per class id, m² (every face counted, sampled on a grid of
    /// [`AREA_SAMPLE_STEP_M`]; exact for patches aligned with that grid).
    pub fn class_areas(&self) -> &[f64] {
        &self.class_areas
    }

    /// Samples covering every face on a grid of cells at most `step_m` a side (cell centres, with
    /// their class and area): ground truth for coverage and per-class area evaluation.
    pub fn surface_samples(&self, step_m: f64) -> Result<Vec<SurfaceSample>> {
        if !(step_m.is_finite() && step_m >= 1e-4) {
            return Err(Error::InvalidInput(format!(
                "surface sample step {step_m} m must be at least 0.1 mm"
            )));
        }
        let mut out = Vec::new();
        for (fi, f) in self.faces.iter().enumerate() {
            let nu = (f.size[0] / step_m).ceil().max(1.0) as usize;
            let nv = (f.size[1] / step_m).ceil().max(1.0) as usize;
            let (du, dv) = (f.size[0] / nu as f64, f.size[1] / nv as f64);
            for j in 0..nv {
                let v = (j as f64 + 0.5) * dv;
                for i in 0..nu {
                    let u = (i as f64 + 0.5) * du;
                    out.push(SurfaceSample {
                        point: f.origin + f.u_axis.into_inner() * u + f.v_axis.into_inner() * v,
                        normal: f.normal,
                        class: f.class_at_uv(u, v),
                        surface: fi,
                        area_m2: du * dv,
                    });
                }
            }
        }
        Ok(out)
    }

    /// The first surface hit by the ray from `origin` along `dir` (need not be unit), if any.
    pub fn cast_ray(&self, origin: &Point3<f64>, dir: &Vector3<f64>) -> Option<Hit> {
        self.cast_ray_max(origin, dir, f64::MAX)
    }

    /// As [`Scene::cast_ray`], ignoring hits farther than `max_distance` metres.
    pub fn cast_ray_max(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        max_distance: f64,
    ) -> Option<Hit> {
        let n = dir.norm();
        if !(n > 0.0 && n.is_finite()) {
            return None;
        }
        let d = dir / n;
        let ray = Ray::new(to_glam(&origin.coords), to_glam(&d));
        let max = max_distance.min(f32::MAX as f64) as f32;
        let (tri, toi) = CompositeShapeRef(&self.mesh).cast_local_ray(&ray, max, false)?;
        let fi = self.face_of_triangle(tri);
        let f = &self.faces[fi];
        // refine the distance in f64 on the face plane (f32 mesh only picks the face)
        let denom = d.dot(&f.normal);
        let distance = if denom.abs() > 1e-9 {
            (f.origin - origin).dot(&f.normal) / denom
        } else {
            toi as f64
        };
        let point = origin + d * distance;
        let normal = if denom > 0.0 { -f.normal } else { f.normal };
        let uv = f.uv(&point);
        Some(Hit {
            distance,
            point,
            normal,
            class: f.class_at_uv(uv[0], uv[1]),
            surface: fi,
            uv,
        })
    }

    /// Whether the straight segment from `a` to `b` crosses a surface (ends excluded by `eps` m).
    pub fn occluded(&self, a: &Point3<f64>, b: &Point3<f64>, eps: f64) -> bool {
        let d = b - a;
        let len = d.norm();
        if len <= 2.0 * eps {
            return false;
        }
        let u = d / len;
        let start = a + u * eps;
        let ray = Ray::new(to_glam(&start.coords), to_glam(&u));
        CompositeShapeRef(&self.mesh)
            .cast_local_ray(&ray, (len - 2.0 * eps) as f32, false)
            .is_some()
    }

    /// The surface point nearest to `p` (`None` only for a non-finite `p`).
    pub fn nearest_surface(&self, p: &Point3<f64>) -> Option<NearestSurface> {
        if !p.coords.iter().all(|x| x.is_finite()) {
            return None;
        }
        let (tri, proj) = CompositeShapeRef(&self.mesh).project_local_point(
            to_glam(&p.coords),
            f32::MAX,
            false,
        )?;
        let fi = self.face_of_triangle(tri);
        let f = &self.faces[fi];
        // exact f64 projection onto the face rectangle
        let uv = f.uv(p);
        let (u, v) = (uv[0].clamp(0.0, f.size[0]), uv[1].clamp(0.0, f.size[1]));
        let q = f.origin + f.u_axis.into_inner() * u + f.v_axis.into_inner() * v;
        let _ = proj;
        Some(NearestSurface {
            point: q,
            distance: (q - p).norm(),
            class: f.class_at_uv(u, v),
            surface: fi,
        })
    }

    /// Class id of the surface point nearest to `p`.
    pub fn class_at(&self, p: &Point3<f64>) -> Option<u8> {
        self.nearest_surface(p).map(|n| n.class)
    }

    /// Distance from `p` to the nearest surface, metres (infinite for a non-finite `p`).
    pub fn distance_to_surface(&self, p: &Point3<f64>) -> f64 {
        self.nearest_surface(p)
            .map_or(f64::INFINITY, |n| n.distance)
    }

    /// The name of class id `class`; an error naming the scene's classes if there is none.
    fn class_name_of(&self, class: u8) -> Result<String> {
        self.classes.get(class as usize).cloned().ok_or_else(|| {
            Error::InvalidInput(format!("class id {class} is not in {:?}", self.classes))
        })
    }

    /// Make every face one class with no patches (single-surface scenes, `--material`).
    pub fn set_single_class(&mut self, class: u8) -> Result<()> {
        let name = self.class_name_of(class)?;
        for f in &mut self.faces {
            f.class = class;
            f.patches.clear();
        }
        for s in &mut self.description.surfaces {
            match s {
                SurfaceSpec::Quad { class, patches, .. } => {
                    *class = name.clone();
                    patches.clear();
                }
                SurfaceSpec::Box { class, faces, .. } => {
                    *class = name.clone();
                    faces.clear();
                }
            }
        }
        self.class_areas = class_areas_of(&self.faces, self.classes.len());
        Ok(())
    }

    /// Override fields of class `class`'s material.
    pub fn override_material(&mut self, class: u8, o: &MaterialOverride) -> Result<()> {
        let name = self.class_name_of(class)?;
        let m = self.materials[class as usize].with(o);
        m.validate()
            .map_err(|e| Error::InvalidInput(format!("material \"{name}\": {e}")))?;
        self.materials[class as usize] = m;
        let entry = self.description.materials.entry(name).or_default();
        *entry = merge_override(entry, o);
        Ok(())
    }

    /// Class id of a class name.
    pub fn class_id(&self, name: &str) -> Option<u8> {
        self.classes.iter().position(|c| c == name).map(|i| i as u8)
    }
}

fn merge_override(a: &MaterialOverride, b: &MaterialOverride) -> MaterialOverride {
    MaterialOverride {
        albedo: b.albedo.or(a.albedo),
        specular: b.specular.or(a.specular),
        roughness_rad: b.roughness_rad.or(a.roughness_rad),
        pattern: b.pattern.or(a.pattern),
        texture: b.texture.or(a.texture),
        scale_m: b.scale_m.or(a.scale_m),
    }
}

/// Box faces: name, normal axis, normal sign, u axis, v axis (u × v = outward normal).
const BOX_FACES: [(&str, usize, f64, usize, usize); 6] = [
    ("+x", 0, 1.0, 1, 2),
    ("-x", 0, -1.0, 2, 1),
    ("+y", 1, 1.0, 2, 0),
    ("-y", 1, -1.0, 0, 2),
    ("+z", 2, 1.0, 0, 1),
    ("-z", 2, -1.0, 1, 0),
];

#[allow(clippy::too_many_arguments)]
fn make_face(
    name: String,
    surface: usize,
    origin: Point3<f64>,
    u: Vector3<f64>,
    v: Vector3<f64>,
    class: u8,
    patches: Vec<Patch>,
    scene_seed: u64,
) -> Face {
    let size = [u.norm(), v.norm()];
    let u_axis = Unit::new_normalize(u);
    let v_axis = Unit::new_normalize(v);
    let normal = Unit::new_normalize(u.cross(&v));
    let texture_seed = hash3(mix64(scene_seed), name_hash(&name), 0x7E57);
    Face {
        name,
        surface,
        origin,
        u_axis,
        v_axis,
        normal,
        size,
        class,
        patches,
        texture_seed,
    }
}

fn class_areas_of(faces: &[Face], n_classes: usize) -> Vec<f64> {
    let mut areas = vec![0.0; n_classes];
    for f in faces {
        if f.patches.is_empty() {
            areas[f.class as usize] += f.area();
            continue;
        }
        let nu = ((f.size[0] / AREA_SAMPLE_STEP_M).ceil() as usize).clamp(1, 4000);
        let nv = ((f.size[1] / AREA_SAMPLE_STEP_M).ceil() as usize).clamp(1, 4000);
        let (du, dv) = (f.size[0] / nu as f64, f.size[1] / nv as f64);
        let mut counts = vec![0usize; n_classes];
        for j in 0..nv {
            let v = (j as f64 + 0.5) * dv;
            for i in 0..nu {
                let u = (i as f64 + 0.5) * du;
                counts[f.class_at_uv(u, v) as usize] += 1;
            }
        }
        for (a, c) in areas.iter_mut().zip(counts) {
            *a += c as f64 * du * dv;
        }
    }
    areas
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane_json() -> &'static str {
        r#"{
          "name": "t", "classes": ["painted","timber","rusted","blasted"],
          "view": {"point": [0,0,0], "normal": [0,0,1]},
          "surfaces": [
            {"type": "quad", "name": "p", "origin": [-1,-1,0], "u": [2,0,0], "v": [0,2,0],
             "class": "painted",
             "patches": [ {"class": "rusted", "rect": [0.5, 0.5, 1.0, 1.0]},
                          {"class": "timber", "polygon": [[1.2,1.2],[1.8,1.2],[1.5,1.8]]} ]}
          ]}"#
    }

    fn scene() -> Scene {
        Scene::from_description(serde_json::from_str(plane_json()).unwrap()).unwrap()
    }

    #[test]
    fn ray_hits_plane_with_class() {
        let s = scene();
        let h = s
            .cast_ray(
                &Point3::new(-0.25, -0.25, 1.0),
                &Vector3::new(0.0, 0.0, -2.0),
            )
            .unwrap();
        assert!((h.distance - 1.0).abs() < 1e-9);
        assert_eq!(h.class, 2);
        assert!((h.normal.z - 1.0).abs() < 1e-12);
        // from below: normal flipped towards the origin
        let h = s
            .cast_ray(&Point3::new(-0.8, -0.8, -0.5), &Vector3::new(0.0, 0.0, 1.0))
            .unwrap();
        assert!((h.normal.z + 1.0).abs() < 1e-12);
        assert_eq!(h.class, 0);
        let h = s
            .cast_ray(&Point3::new(0.5, 0.4, 1.0), &Vector3::new(0.0, 0.0, -1.0))
            .unwrap();
        assert_eq!(h.class, 1);
        assert!(s
            .cast_ray(&Point3::new(3.0, 0.0, 1.0), &Vector3::new(0.0, 0.0, -1.0))
            .is_none());
    }

    #[test]
    fn nearest_and_distance() {
        let s = scene();
        assert!((s.distance_to_surface(&Point3::new(0.1, 0.2, 0.3)) - 0.3).abs() < 1e-9);
        assert_eq!(s.class_at(&Point3::new(-0.25, -0.25, 0.01)), Some(2));
        // beyond the edge: distance to the rim
        let d = s.distance_to_surface(&Point3::new(2.0, 0.0, 0.0));
        assert!((d - 1.0).abs() < 1e-9, "{d}");
    }

    #[test]
    fn areas_per_class() {
        let s = scene();
        let a = s.class_areas();
        assert!((a[2] - 0.25).abs() < 1e-9, "{a:?}");
        // triangle 0.6 × 0.6 / 2 = 0.18, sampled on a 2 mm grid
        assert!((a[1] - 0.18).abs() < 0.002, "{a:?}");
        assert!((a.iter().sum::<f64>() - 4.0).abs() < 1e-9);
    }

    #[test]
    fn surface_samples_cover_the_class_areas() {
        let s = scene();
        let samples = s.surface_samples(0.01).unwrap();
        assert_eq!(samples.len(), 200 * 200);
        let mut a = [0.0; 4];
        for p in &samples {
            a[p.class as usize] += p.area_m2;
            assert!(s.distance_to_surface(&p.point) < 1e-9);
            assert_eq!(s.class_at(&p.point), Some(p.class));
        }
        for (c, (x, y)) in a.iter().zip(s.class_areas()).enumerate() {
            assert!((x - y).abs() < 0.01, "class {c}: {x} vs {y}");
        }
        assert!(s.surface_samples(0.0).is_err());
    }

    #[test]
    fn box_faces_point_outwards() {
        let j = r#"{"name":"b","classes":["painted","timber","rusted","blasted"],
          "view":{"point":[0,0,0],"normal":[1,0,0]},
          "surfaces":[{"type":"box","name":"b","center":[0,0,0],"size":[1,2,3],"rotation_rpy_deg":[0,0,90],
            "class":"timber","faces":{"+z":[{"class":"blasted","rect":[0,0,0.5,2]}]}}]}"#;
        let s = Scene::from_description(serde_json::from_str(j).unwrap()).unwrap();
        assert_eq!(s.faces().len(), 6);
        for f in s.faces() {
            let c = f.origin.coords
                + f.u_axis.into_inner() * f.size[0] / 2.0
                + f.v_axis.into_inner() * f.size[1] / 2.0;
            assert!(c.dot(&f.normal) > 0.0, "{} points inwards", f.name);
        }
        let a = s.class_areas();
        assert!(
            (a[3] - 1.0).abs() < 1e-9 && (a.iter().sum::<f64>() - 22.0).abs() < 1e-9,
            "{a:?}"
        );
        // yaw 90°: the box's x edge (1 m) now runs along world y
        let h = s
            .cast_ray(&Point3::new(5.0, 0.0, 0.0), &Vector3::new(-1.0, 0.0, 0.0))
            .unwrap();
        assert!((h.distance - 4.0).abs() < 1e-9, "{}", h.distance);
    }

    fn bridge() -> Scene {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/bridge_channel.json");
        Scene::load(&p).unwrap()
    }

    #[test]
    fn scene_is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<Scene>();
    }

    proptest::proptest! {
        #![proptest_config(proptest::test_runner::Config::with_cases(256))]
        /// A hit lies on the surface, carries the class found there, faces the ray, and nothing
        /// is in between.
        #[test]
        fn hits_are_consistent(ox in 0.2f64..0.7, oy in -1.0f64..1.0, oz in 0.0f64..0.7,
                               dx in 0.2f64..1.0, dy in -0.5f64..0.5, dz in -0.5f64..0.5) {
            let s = bridge();
            let o = Point3::new(ox, oy, oz);
            let d = Vector3::new(dx, dy, dz);
            if let Some(h) = s.cast_ray(&o, &d) {
                proptest::prop_assert!(s.distance_to_surface(&h.point) < 1e-6);
                proptest::prop_assert!(h.normal.dot(&d) <= 0.0);
                proptest::prop_assert!((h.point - o).norm() - h.distance < 1e-9);
                proptest::prop_assert!(!s.occluded(&o, &h.point, 1e-4));
                let f = &s.faces()[h.surface];
                proptest::prop_assert_eq!(h.class, f.class_at_uv(h.uv[0], h.uv[1]));
                proptest::prop_assert!(h.uv[0] > -1e-6 && h.uv[0] < f.size[0] + 1e-6);
                proptest::prop_assert!(h.uv[1] > -1e-6 && h.uv[1] < f.size[1] + 1e-6);
            }
        }
    }

    #[test]
    fn bad_descriptions_say_what() {
        let bad = plane_json().replace("\"rusted\", \"rect\"", "\"rust\", \"rect\"");
        let e = Scene::from_description(serde_json::from_str(&bad).unwrap())
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown class \"rust\""), "{e}");
        let bad = plane_json().replace("[0.5, 0.5, 1.0, 1.0]", "[2.5, 0.5, 3.0, 1.0]");
        let e = Scene::from_description(serde_json::from_str(&bad).unwrap())
            .unwrap_err()
            .to_string();
        assert!(e.contains("outside"), "{e}");
        let bad = plane_json().replace("\"u\": [2,0,0]", "\"u\": [2,0.5,0]");
        let e = Scene::from_description(serde_json::from_str(&bad).unwrap())
            .unwrap_err()
            .to_string();
        assert!(e.contains("perpendicular"), "{e}");
    }
}
