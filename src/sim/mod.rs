//! The built-in simulator: renders RGB-D frames, sweeps and light stacks of structures described
//! under `maps/`, with a near-field light, procedural surface textures and sensor noise.
