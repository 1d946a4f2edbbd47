//! IK round trip on robots/ur5e_camera.urdf: for seeded random joint configurations within the
//! limits, the camera pose FK(q) is the target; IK (without a seed) must return joints whose FK is
//! within 1 mm and 0.1° of it, within the limits. The success rate is printed and must be ≥ 95 %.

use std::path::Path;

use surfmap::robot::{IkOptions, RobotModel};

#[test]
fn fk_of_ik_is_within_1mm_and_0_1_degree() {
    let robot = RobotModel::from_file(Path::new("robots/ur5e_camera.urdf")).unwrap();
    let chain = robot.chain("camera_color_optical_frame").unwrap();
    let mut state = 12345u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let n = 200;
    let mut ok = 0;
    let mut worst = (0.0f64, 0.0f64);
    let options = IkOptions::default();
    for _ in 0..n {
        let q: Vec<f64> = (0..chain.dof())
            .map(|_| -std::f64::consts::PI + 2.0 * std::f64::consts::PI * uniform())
            .collect();
        let target = chain.forward_vec(&q);
        let Ok(sol) = chain.inverse(&target, None, &options) else {
            continue;
        };
        assert!(chain.within_limits(&sol.variables, 0.0), "limits violated");
        let got = chain.forward(&sol.positions).unwrap();
        let dp = (got.translation.vector - target.translation.vector).norm();
        let dr = got.rotation.angle_to(&target.rotation).to_degrees();
        assert!(dp < 1e-3 && dr < 0.1, "solution off by {dp} m, {dr} deg");
        worst = (worst.0.max(dp), worst.1.max(dr));
        ok += 1;
    }
    let rate = ok as f64 / n as f64;
    println!(
        "IK round trip: {ok}/{n} = {:.1} % solved; worst {:.2e} m, {:.2e} deg",
        100.0 * rate,
        worst.0,
        worst.1
    );
    assert!(rate >= 0.95, "success rate {rate}");
}
