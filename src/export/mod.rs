//! Export of maps and images for people and other tools: PLY point clouds, area reports, pictures.
