//! The built-in simulator: renders RGB-D frames of structures described under `maps/` with a
//! near-field light (paper 1, eq. 1 Torrance–Sparrow shading, 1/r² fall-off, no ambient light),
//! procedural surface textures per surface type, and sensor noise. [`scene`] reads the structure
//! files and answers ray, nearest-point, class and area queries (world frame, metres);
//! [`material`] and [`texture`] give the reflectance; [`render`](mod@render) makes frames; [`view`] places
//! cameras (ROS optical frame); [`truth`] writes `truth.json`. [`stack`] renders the light stacks
//! of paper 2 (an analytic sample under a 42-LED hemisphere, its own self-contained renderer).
//!
//! ```no_run
//! use surfmap::sim::{self, render::RenderOptions, scene::Scene};
//! use surfmap::{CameraIntrinsics, LightSource};
//! let scene = Scene::load("maps/plane.json".as_ref()).unwrap();
//! let camera = CameraIntrinsics::centred(640, 480, 525.0);
//! let pose = sim::view::camera_at_view(scene.view(), 0.5, 0.0).unwrap();
//! let light = LightSource::at(0.06, -0.04, 0.0);
//! let out = sim::render::render(&scene, &camera, &pose, &light, &RenderOptions::default());
//! out.frame.write("out/frame".as_ref()).unwrap();
//! ```

pub mod material;
pub mod render;
pub mod rng;
pub mod scene;
pub mod stack;
pub mod sweep;
pub mod texture;
pub mod truth;
pub mod view;

pub use material::{Material, MaterialOverride, CLASS_NAMES};
pub use render::{render, RenderOptions, RenderTruth, Rendered};
pub use scene::{Hit, Scene};
pub use view::{camera_at_view, camera_looking_at, camera_looking_at_up};
