//! The single-view core: one RGB-D observation to per-pixel class posteriors (DESIGN.md). Every
//! caller (classify, fuse, the planner's predictions, the simulator's checks) uses this function.
