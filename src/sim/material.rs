//! Reflectance parameters of the surface types, in the terms of paper 1, eq. 1 (Torrance–Sparrow
//! with constant Fresnel term and unit geometric attenuation): a linear-RGB diffuse albedo `k_d`
//! (mean, modulated by a procedural [`Pattern`]), a white specular ratio `k_s` and a facet slope
//! spread `σ` (radians). Defaults are physically plausible: glossy grey-green bridge paint, brown
//! timber, orange-brown rust, metallic-grey grit-blasted steel; a scene file may override any field.

use serde::{Deserialize, Serialize};

use super::texture::{self, Pattern};

/// The fixed class list: index = class id in labels.png and everywhere else.
pub const CLASS_NAMES: [&str; 4] = ["painted", "timber", "rusted", "blasted"];

/// Class id of painted steel.
pub const PAINTED: u8 = 0;
/// Class id of timber.
pub const TIMBER: u8 = 1;
/// Class id of rusted steel.
pub const RUSTED: u8 = 2;
/// Class id of grit-blasted steel.
pub const BLASTED: u8 = 3;

/// How one surface type reflects light.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Mean diffuse albedo `k_d` per linear RGB channel, in [0, 1].
    pub albedo: [f64; 3],
    /// Specular ratio `k_s` of eq. 1 (the same for every channel: a dielectric highlight is white).
    pub specular: f64,
    /// Facet slope spread `σ` of eq. 1, radians.
    pub roughness_rad: f64,
    /// Procedural pattern modulating the albedo.
    pub pattern: Pattern,
    /// Contrast of the pattern: 0 = uniform, 1 = the default look.
    pub texture: f64,
    /// Feature size of the pattern, metres (ring spacing, pit cell, grit size, ...).
    pub scale_m: f64,
}

/// Optional overrides of a [`Material`]'s fields, as written in a scene file.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialOverride {
    /// See [`Material::albedo`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub albedo: Option<[f64; 3]>,
    /// See [`Material::specular`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub specular: Option<f64>,
    /// See [`Material::roughness_rad`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roughness_rad: Option<f64>,
    /// See [`Material::pattern`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pattern: Option<Pattern>,
    /// See [`Material::texture`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub texture: Option<f64>,
    /// See [`Material::scale_m`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale_m: Option<f64>,
}

impl Material {
    /// The default material of a class name, `None` for a name outside [`CLASS_NAMES`].
    pub fn default_for(class: &str) -> Option<Material> {
        Some(match class {
            "painted" => Material {
                albedo: [0.20, 0.30, 0.32],
                specular: 1.5,
                roughness_rad: 0.04,
                pattern: Pattern::Paint,
                texture: 1.0,
                scale_m: 0.05,
            },
            "timber" => Material {
                albedo: [0.42, 0.28, 0.16],
                specular: 0.0,
                roughness_rad: 0.3,
                pattern: Pattern::Grain,
                texture: 1.0,
                scale_m: 0.008,
            },
            "rusted" => Material {
                albedo: [0.30, 0.14, 0.07],
                specular: 0.0,
                roughness_rad: 0.3,
                pattern: Pattern::Rust,
                texture: 1.0,
                scale_m: 0.006,
            },
            "blasted" => Material {
                albedo: [0.30, 0.30, 0.31],
                specular: 0.05,
                roughness_rad: 0.35,
                pattern: Pattern::Speckle,
                texture: 1.0,
                scale_m: 0.0008,
            },
            _ => return None,
        })
    }

    /// This material with the fields of `o` that are set replaced.
    pub fn with(mut self, o: &MaterialOverride) -> Material {
        if let Some(a) = o.albedo {
            self.albedo = a;
        }
        if let Some(s) = o.specular {
            self.specular = s;
        }
        if let Some(r) = o.roughness_rad {
            self.roughness_rad = r;
        }
        if let Some(p) = o.pattern {
            self.pattern = p;
        }
        if let Some(t) = o.texture {
            self.texture = t;
        }
        if let Some(s) = o.scale_m {
            self.scale_m = s;
        }
        self
    }

    /// Check the values; the message names the bad field.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if !self.albedo.iter().all(|a| (0.0..=1.0).contains(a)) {
            return Err(format!(
                "albedo {:?} must be three values in [0, 1]",
                self.albedo
            ));
        }
        if !(self.specular.is_finite() && self.specular >= 0.0) {
            return Err(format!("specular {} must be ≥ 0", self.specular));
        }
        if !(self.roughness_rad.is_finite() && self.roughness_rad > 0.0) {
            return Err(format!("roughness_rad {} must be > 0", self.roughness_rad));
        }
        if !(self.texture.is_finite() && (0.0..=2.0).contains(&self.texture)) {
            return Err(format!("texture {} must be in [0, 2]", self.texture));
        }
        if !(self.scale_m.is_finite() && self.scale_m > 0.0) {
            return Err(format!("scale_m {} must be > 0 metres", self.scale_m));
        }
        Ok(())
    }

    /// The diffuse albedo `k_d` at face coordinates (u, v) metres of a face with texture `seed`.
    #[inline]
    pub fn albedo_at(&self, u: f64, v: f64, seed: u64) -> [f64; 3] {
        let m = texture::multiplier(self.pattern, u, v, seed, self.texture, self.scale_m);
        [
            (self.albedo[0] * m[0]).clamp(0.0, 1.0),
            (self.albedo[1] * m[1]).clamp(0.0, 1.0),
            (self.albedo[2] * m[2]).clamp(0.0, 1.0),
        ]
    }

    /// The bracket of eq. 1 for one channel: `k_d cos θ_i + k_s / cos θ_r · exp(−α² / 2σ²)`.
    #[inline]
    pub fn torrance_sparrow(
        kd: f64,
        ks: f64,
        sigma: f64,
        cos_i: f64,
        cos_r: f64,
        alpha: f64,
    ) -> f64 {
        let spec = if ks > 0.0 && cos_r > 1e-3 {
            ks / cos_r * (-alpha * alpha / (2.0 * sigma * sigma)).exp()
        } else {
            0.0
        };
        kd * cos_i + spec
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_exist_and_validate() {
        for c in CLASS_NAMES {
            Material::default_for(c).unwrap().validate().unwrap();
        }
        assert!(Material::default_for("concrete").is_none());
    }

    #[test]
    fn eq1_peak_and_lambert() {
        // at α = 0, θ_r = 0 the bracket is k_d cos θ_i + k_s
        let v = Material::torrance_sparrow(0.3, 1.5, 0.04, 1.0, 1.0, 0.0);
        assert!((v - 1.8).abs() < 1e-12);
        // one σ off the mirror direction the lobe is exp(−1/2) of its peak
        let v = Material::torrance_sparrow(0.0, 1.0, 0.1, 1.0, 1.0, 0.1);
        assert!((v - (-0.5f64).exp()).abs() < 1e-12);
        // matte: pure Lambert
        let v = Material::torrance_sparrow(0.5, 0.0, 0.1, 0.6, 0.9, 0.0);
        assert!((v - 0.3).abs() < 1e-12);
    }

    #[test]
    fn override_replaces_only_given_fields() {
        let m = Material::default_for("painted").unwrap();
        let o = MaterialOverride {
            specular: Some(0.0),
            ..Default::default()
        };
        let n = m.with(&o);
        assert_eq!(n.specular, 0.0);
        assert_eq!(n.albedo, m.albedo);
    }
}
