//! The multi-view surface-type map: sparse voxel-hashed surfels in the robot base frame, each with
//! a Bayesian class belief fused in log space from many observations.
