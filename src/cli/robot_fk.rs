//! `surfmap robot fk`: the pose of a link in the URDF root frame for given joint values, as JSON
//! `{"position":[x,y,z],"quaternion_xyzw":[x,y,z,w]}` (metres; radians in, unit quaternion out).

use std::path::PathBuf;

use anyhow::Context;
use surfmap::robot::{JointPositions, RobotModel};

/// Arguments of `surfmap robot fk`.
#[derive(clap::Args)]
pub struct Args {
    /// The robot description (URDF, xacro already expanded).
    #[arg(long)]
    pub robot: PathBuf,
    /// The link whose pose is wanted (e.g. camera_color_optical_frame).
    #[arg(long)]
    pub link: String,
    /// Joint values NAME=VALUE,NAME=VALUE,... (radians or metres).
    #[arg(long, allow_hyphen_values = true, default_value = "")]
    pub joints: String,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    let robot = RobotModel::from_file(&args.robot)?;
    let joints = JointPositions::parse(&args.joints).context("--joints")?;
    let chain = robot
        .chain(&args.link)
        .with_context(|| args.robot.display().to_string())?;
    let q = chain
        .variable_vector(&joints)
        .with_context(|| format!("{} --joints", args.robot.display()))?;
    for ((name, v), (lo, hi)) in chain.variable_names().iter().zip(&q).zip(chain.limits()) {
        if v < lo || v > hi {
            anyhow::bail!(
                "{} --joints: joint '{name}' = {v} is outside its limits [{lo}, {hi}]",
                args.robot.display()
            );
        }
    }
    let link_to_root = chain
        .forward(&joints)
        .with_context(|| format!("{} --joints", args.robot.display()))?;
    let t = link_to_root.translation.vector;
    let q = link_to_root.rotation.coords; // (i, j, k, w)
    println!(
        "{}",
        serde_json::json!({
            "position": [t.x, t.y, t.z],
            "quaternion_xyzw": [q.x, q.y, q.z, q.w],
        })
    );
    Ok(())
}
