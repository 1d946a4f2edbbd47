//! Geometry of one depth image: back-projection to an organised point cloud in the camera optical
//! frame (metres), PCA surface normals (paper 1, ref. [19]) and RANSAC plane fitting (ref. [18]).
