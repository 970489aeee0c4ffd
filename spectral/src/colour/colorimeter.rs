//! Reflectance → XYZ under one illuminant (white at Y = 1), and on to CIELAB.

use super::illuminant::Illuminant;
use super::lab::Lab;
use super::observer::CIE1931;
use crate::spectrum::N_SAMPLES;
use glam::DVec3;

/// Reflectance → XYZ under one illuminant, with the weights `x̄S/Σȳ S` precomputed.
#[derive(Clone, Debug)]
pub struct Colorimeter {
    /// Name of the illuminant.
    pub illuminant: &'static str,
    weights: [[f64; N_SAMPLES]; 3],
    white: DVec3,
}

impl Colorimeter {
    /// Builds the weights for `illuminant` and the CIE 1931 2° observer.
    pub fn new(illuminant: &Illuminant) -> Colorimeter {
        let cmf = &*CIE1931;
        let norm: f64 = (0..N_SAMPLES).map(|i| cmf[i][1] * illuminant.spd[i]).sum();
        let weights =
            std::array::from_fn(|c| std::array::from_fn(|i| cmf[i][c] * illuminant.spd[i] / norm));
        let mut m = Colorimeter {
            illuminant: illuminant.name,
            weights,
            white: DVec3::ZERO,
        };
        m.white = m.xyz(&[1.0; N_SAMPLES]);
        m
    }

    /// Tristimulus values of a reflectance, with the perfect white at Y = 1.
    pub fn xyz(&self, reflectance: &[f64]) -> DVec3 {
        let w = &self.weights;
        let mut xyz = DVec3::ZERO;
        for (i, &r) in reflectance.iter().enumerate().take(N_SAMPLES) {
            xyz += r * DVec3::new(w[0][i], w[1][i], w[2][i]);
        }
        xyz
    }

    /// The same for a reflectance stored in `f32`.
    pub fn xyz_f32(&self, reflectance: &[f32]) -> DVec3 {
        let r: Vec<f64> = reflectance.iter().map(|&v| v as f64).collect();
        self.xyz(&r)
    }

    /// XYZ of the perfect white under this illuminant (Y = 1).
    pub fn white(&self) -> DVec3 {
        self.white
    }

    /// CIELAB of a reflectance relative to this illuminant's perfect white.
    pub fn lab(&self, reflectance: &[f64]) -> Lab {
        Lab::from_xyz(self.xyz(reflectance), self.white)
    }

    /// CIELAB of an `f32` reflectance relative to this illuminant's perfect white.
    pub fn lab_f32(&self, reflectance: &[f32]) -> Lab {
        Lab::from_xyz(self.xyz_f32(reflectance), self.white)
    }

    /// The weight functions `[x̄S, ȳS, z̄S] / Σȳ S`, one row per tristimulus value.
    pub fn weights(&self) -> &[[f64; N_SAMPLES]; 3] {
        &self.weights
    }
}
