//! Next-best-view and inspection-sweep planning over the surface map.
