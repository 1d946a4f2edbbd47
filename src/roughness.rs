//! ISO 25178-2 areal roughness parameters of a height map (paper 2, section 3).
