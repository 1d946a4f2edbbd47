//! Robot kinematics from a URDF: the joint chain from the root link to the camera link, forward
//! kinematics and inverse kinematics, with poses as `nalgebra::Isometry3<f64>` in metres/radians.
