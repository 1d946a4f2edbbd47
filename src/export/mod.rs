//! Export of maps for people and other tools: a per-surfel table ([`table`]) written as PLY point
//! clouds that Open3D, CloudCompare and plyfile read ([`ply`]), per-class area reports in JSON and
//! CSV ([`report`]), and orthographic pictures of the map coloured by class or confidence with a
//! legend ([`picture`], drawn with a built-in bitmap [`font`]), a ROS 2 MCAP log of the surfel
//! cloud and the fused camera poses for RViz and Foxglove ([`ros_log`]), and the per-surfel BRDF fit of
//! paper 2's model with its per-class distributions ([`brdf`]). Colours follow the first paper's
//! scheme ([`colour`]). Positions are metres in the map's (URDF root) frame.

pub mod brdf;
pub mod colour;
pub mod font;
pub mod picture;
pub mod ply;
pub mod report;
pub mod ros_log;
pub mod table;

pub use brdf::{BrdfReport, BrdfSettings, MapBrdf};
pub use report::{AreaReport, ClassArea};
pub use table::{surfel_table, SurfelRow};
