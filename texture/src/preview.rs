//! Previews: a reflectance re-lit under an illuminant and shown on an sRGB display, and the
//! colour ramp of the ΔE2000 heat map.
//!
//! Re-lighting: reflectance → XYZ under the illuminant (its perfect white at Y = 1) → von Kries
//! adaptation in the Bradford cone space from the illuminant's white to D65's (the spectral D65
//! white the RGB spaces use) → linear sRGB → clip to `[0, 1]` → sRGB curve → 8 bits. Under D65
//! the adaptation is the identity and a model whose spectra have their texel's RGB reproduces the
//! input texture; under other lights the previews differ only by the colour shifts the spectra
//! cause (metamerism), not by the light's own tint, so they compare side by side.

use glam::{DMat3, DVec3};
use uplift_spectral::colour::{srgb_encode, Colorimeter, Gamut, Illuminant, RgbSpace};
use uplift_spectral::spectrum::N_SAMPLES;

/// The Bradford matrix: XYZ → sharpened cone responses (Lam 1985).
pub const BRADFORD: DMat3 = DMat3::from_cols_array(&[
    0.8951, -0.7502, 0.0389, // first column
    0.2664, 1.7135, -0.0685, // second column
    -0.1614, 0.0367, 1.0296, // third column
]);

/// Von Kries adaptation in the Bradford space, taking colours seen under white `from` to the
/// corresponding colours under white `to` (both XYZ of the same scale).
pub fn bradford_adaptation(from: DVec3, to: DVec3) -> DMat3 {
    let s = BRADFORD * from;
    let d = BRADFORD * to;
    BRADFORD.inverse() * DMat3::from_diagonal(d / s) * BRADFORD
}

/// Reflectance → display sRGB under one illuminant, with the adaptation folded into the weights.
#[derive(Clone, Debug)]
pub struct Relight {
    /// Canonical name of the illuminant.
    pub illuminant: &'static str,
    weights: [[f64; N_SAMPLES]; 3],
}

impl Relight {
    /// Builds the weights `M_sRGB · M_Bradford(white → D65) · [x̄S, ȳS, z̄S]/Σȳ S` per sample.
    pub fn new(illuminant: &Illuminant) -> Relight {
        let judge = Colorimeter::new(illuminant);
        let srgb = RgbSpace::shared(Gamut::Srgb);
        let m = srgb.xyz_to_rgb * bradford_adaptation(judge.white(), srgb.light.white());
        let w = judge.weights();
        let weights = std::array::from_fn(|c| {
            std::array::from_fn(|i| {
                let v = m * DVec3::new(w[0][i], w[1][i], w[2][i]);
                v[c]
            })
        });
        Relight {
            illuminant: illuminant.name,
            weights,
        }
    }

    /// Linear display sRGB (D65-adapted, not clipped) of a reflectance on the standard grid.
    #[inline]
    pub fn linear(&self, s: &[f32; N_SAMPLES]) -> [f64; 3] {
        let w = &self.weights;
        let (mut r, mut g, mut b) = (0.0, 0.0, 0.0);
        for (i, &v) in s.iter().enumerate() {
            let v = v as f64;
            r += v * w[0][i];
            g += v * w[1][i];
            b += v * w[2][i];
        }
        [r, g, b]
    }

    /// 8-bit sRGB of a reflectance: [`Relight::linear`], clipped, encoded, rounded.
    #[inline]
    pub fn srgb8(&self, s: &[f32; N_SAMPLES]) -> [u8; 3] {
        self.linear(s).map(encode8)
    }
}

/// [`Relight::srgb8`] under each of `relights` into `out` (one per relight): the same sums, three
/// illuminants at a time in one pass over the spectrum (nine independent sums instead of three).
pub fn srgb8_all(relights: &[Relight], s: &[f32; N_SAMPLES], out: &mut [[u8; 3]]) {
    let mut groups = relights.chunks_exact(3);
    let mut outs = out.chunks_exact_mut(3);
    for (g, o) in (&mut groups).zip(&mut outs) {
        let (w0, w1, w2) = (&g[0].weights, &g[1].weights, &g[2].weights);
        let mut acc = [0f64; 9];
        for (i, &v) in s.iter().enumerate() {
            let v = v as f64;
            acc[0] += v * w0[0][i];
            acc[1] += v * w0[1][i];
            acc[2] += v * w0[2][i];
            acc[3] += v * w1[0][i];
            acc[4] += v * w1[1][i];
            acc[5] += v * w1[2][i];
            acc[6] += v * w2[0][i];
            acc[7] += v * w2[1][i];
            acc[8] += v * w2[2][i];
        }
        for (k, px) in o.iter_mut().enumerate() {
            *px = [acc[3 * k], acc[3 * k + 1], acc[3 * k + 2]].map(encode8);
        }
    }
    let rest = relights.len() - relights.len() % 3;
    let start = rest.min(out.len());
    for (r, px) in relights[rest..].iter().zip(out[start..].iter_mut()) {
        *px = r.srgb8(s);
    }
}

/// Linear `[0, 1]` (clipped; NaN → 0) → 8-bit sRGB: `round(255 · srgb_encode(v))`, found among
/// the 255 linear values where the result steps up (no `powf` per call; the same values).
#[inline]
pub fn encode8(v: f64) -> u8 {
    let v = if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
    steps().partition_point(|&t| t <= v) as u8
}

/// `round(255 · srgb_encode(v))` of a linear `v` in `[0, 1]`, computed.
fn encode8_exact(v: f64) -> u8 {
    (srgb_encode(v) * 255.0).round() as u8
}

/// `steps()[k]` is the least linear value in `[0, 1]` that [`encode8_exact`] takes to `k + 1`
/// or more (found by bisection on the bits of the doubles, which order non-negative values).
fn steps() -> &'static [f64; 255] {
    static STEPS: std::sync::OnceLock<[f64; 255]> = std::sync::OnceLock::new();
    STEPS.get_or_init(|| {
        std::array::from_fn(|k| {
            let target = k as u8 + 1;
            let (mut lo, mut hi) = (0u64, 1f64.to_bits());
            while hi - lo > 1 {
                let mid = lo + (hi - lo) / 2;
                if encode8_exact(f64::from_bits(mid)) >= target {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            f64::from_bits(hi)
        })
    })
}

/// ΔE2000 that maps to white in the heat map; larger differences saturate.
pub const HEAT_SCALE_MAX: f64 = 5.0;

/// Stops of the heat-map ramp, evenly spaced over `0..=HEAT_SCALE_MAX` (every 0.5 ΔE00): the
/// perceptually uniform "inferno" map (matplotlib) from black, its last stop replaced by white.
const HEAT_STOPS: [[f64; 3]; 11] = [
    [0.0, 0.0, 0.0],
    [22.0, 11.0, 57.0],
    [66.0, 10.0, 104.0],
    [106.0, 23.0, 110.0],
    [147.0, 38.0, 103.0],
    [188.0, 55.0, 84.0],
    [221.0, 81.0, 58.0],
    [243.0, 120.0, 25.0],
    [252.0, 165.0, 10.0],
    [246.0, 215.0, 70.0],
    [255.0, 255.0, 255.0],
];

/// Human-readable description of the heat-map scale (also written into reports).
pub const HEAT_SCALE: &str =
    "CIEDE2000 0 → black, then the inferno ramp (one stop per 0.5), ≥ 5 → white";

/// Colour of a ΔE2000 value on the heat-map ramp (NaN → white, like the largest differences).
pub fn heat_colour(de: f64) -> [u8; 3] {
    let t = if de.is_nan() {
        1.0
    } else {
        (de / HEAT_SCALE_MAX).clamp(0.0, 1.0)
    };
    let x = t * (HEAT_STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(HEAT_STOPS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (HEAT_STOPS[i], HEAT_STOPS[i + 1]);
    std::array::from_fn(|c| (a[c] + (b[c] - a[c]) * f).round().clamp(0.0, 255.0) as u8)
}

#[cfg(test)]
mod tests {

    #[test]
    fn srgb8_all_gives_each_relights_srgb8() {
        let relights: Vec<Relight> = ["D65", "F11", "A", "D50", "LED-B1"]
            .iter()
            .map(|n| Relight::new(&uplift_spectral::colour::Illuminant::by_name(n).unwrap()))
            .collect();
        let mut s = [0f32; N_SAMPLES];
        for (k, v) in s.iter_mut().enumerate() {
            *v = 0.2 + 0.6 * ((k as f32) * 0.13).sin().abs();
        }
        for n in 0..=relights.len() {
            let mut out = vec![[0u8; 3]; n];
            srgb8_all(&relights[..n], &s, &mut out);
            let want: Vec<[u8; 3]> = relights[..n].iter().map(|r| r.srgb8(&s)).collect();
            assert_eq!(out, want, "{n} illuminants");
        }
    }

    #[test]
    fn encode8_steps_give_the_computed_values() {
        let mut state = 0x853c_49e6_748f_ea9bu64;
        for i in 0..400_000u32 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let v = (state >> 11) as f64 / (1u64 << 53) as f64;
            // Uniform, then dense near black, where the curve is steepest.
            let v = if i % 2 == 0 { v } else { v * v * v * 0.01 };
            assert_eq!(encode8(v), encode8_exact(v), "{v}");
        }
        for &t in steps() {
            for d in [-2i64, -1, 0, 1, 2] {
                let v = f64::from_bits((t.to_bits() as i64 + d).max(0) as u64).min(1.0);
                assert_eq!(encode8(v), encode8_exact(v), "{v}");
            }
        }
        assert_eq!(encode8(f64::NAN), 0);
        assert_eq!(encode8(-1.0), 0);
        assert_eq!(encode8(2.0), 255);
    }
    use super::*;

    #[test]
    fn adaptation_to_the_same_white_is_identity() {
        let w = DVec3::new(0.95, 1.0, 1.09);
        let m = bradford_adaptation(w, w);
        assert!((m - DMat3::IDENTITY)
            .to_cols_array()
            .iter()
            .all(|v| v.abs() < 1e-12));
    }

    #[test]
    fn perfect_white_is_display_white_under_every_illuminant() {
        for name in ["D65", "A", "F11", "LED-B1"] {
            let r = Relight::new(&Illuminant::by_name(name).unwrap());
            let rgb = r.linear(&[1.0; N_SAMPLES]);
            assert!(
                rgb.iter().all(|v| (v - 1.0).abs() < 1e-9),
                "{name}: {rgb:?}"
            );
            assert_eq!(r.srgb8(&[1.0; N_SAMPLES]), [255; 3]);
        }
    }

    #[test]
    fn heat_ramp_ends_and_is_monotone_in_lightness() {
        assert_eq!(heat_colour(0.0), [0, 0, 0]);
        assert_eq!(heat_colour(5.0), [255, 255, 255]);
        assert_eq!(heat_colour(50.0), [255, 255, 255]);
        assert_eq!(heat_colour(f64::NAN), [255, 255, 255]);
        let lum = |c: [u8; 3]| 0.2126 * c[0] as f64 + 0.7152 * c[1] as f64 + 0.0722 * c[2] as f64;
        let mut last = -1.0;
        for i in 0..=100 {
            let l = lum(heat_colour(i as f64 * 0.05));
            assert!(l >= last - 1.0, "ramp darkens at {}", i as f64 * 0.05);
            last = l;
        }
    }
}
