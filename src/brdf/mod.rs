//! Multi-illumination reflectance (paper 2): image stacks under many lights, photometric-stereo
//! normals, the anisotropic Phong (Ashikhmin–Shirley) BRDF fit per pixel or per surfel, K-means.
