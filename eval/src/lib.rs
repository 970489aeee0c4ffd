//! Measurements of an uplift, the same for every method (octree model, sigmoid table): D65 round
//! trip, reflectance bounds, continuity under a demanding illuminant, constraint reproduction.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use rayon::prelude::*;
use serde::Serialize;
use uplift_model::model::{to_srgb8, Model};
use uplift_spectral::colour::{delta_e2000, delta_e76, Colorimeter, Lab, RgbSpace};
use uplift_spectral::spectrum::{Samples, N_SAMPLES};

pub use uplift_model::samples::{hero_wavelengths, random_rgb, synthetic_library};

/// Anything that turns linear RGB into a spectrum on the standard grid.
pub trait Uplifter: Sync {
    /// Spectrum of linear RGB `rgb` (in `[0, 1]`).
    fn uplift_linear(&self, rgb: [f64; 3], out: &mut [f32; N_SAMPLES]);
    /// Spectrum of an 8-bit sRGB texel; by default the decoded value's.
    fn uplift_srgb8(&self, q: [u8; 3], out: &mut [f32; N_SAMPLES]) {
        let x = q.map(|v| uplift_spectral::colour::srgb_decode(v as f64 / 255.0));
        self.uplift_linear(x, out)
    }
}

impl Uplifter for Model {
    fn uplift_linear(&self, rgb: [f64; 3], out: &mut [f32; N_SAMPLES]) {
        self.uplift(rgb, out);
    }
    fn uplift_srgb8(&self, q: [u8; 3], out: &mut [f32; N_SAMPLES]) {
        Model::uplift_srgb8(self, q, out);
    }
}

/// Average, high percentiles and maximum of a sample of errors.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Stats {
    /// Number of values.
    pub count: usize,
    /// Mean.
    pub avg: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Maximum.
    pub max: f64,
    /// How many exceed 1.
    pub above_1: usize,
}

impl Stats {
    /// Summarises `values` (sorts them).
    pub fn of(mut values: Vec<f64>) -> Stats {
        if values.is_empty() {
            return Stats::default();
        }
        values.sort_by(|a, b| a.total_cmp(b));
        let n = values.len();
        let q = |f: f64| values[((n as f64 * f) as usize).min(n - 1)];
        Stats {
            count: n,
            avg: values.iter().sum::<f64>() / n as f64,
            p99: q(0.99),
            p999: q(0.999),
            max: values[n - 1],
            above_1: values.iter().filter(|v| **v > 1.0).count(),
        }
    }
}

/// D65 round trip and bounds over random linear RGB.
#[derive(Clone, Debug, Serialize)]
pub struct RoundTrip {
    /// CIEDE2000 between the RGB's colour and its spectrum's colour under D65.
    pub delta_e2000: Stats,
    /// Smallest returned reflectance.
    pub min_reflectance: f32,
    /// Largest returned reflectance.
    pub max_reflectance: f32,
    /// Spectra with a sample outside `[0, 1]`.
    pub out_of_bounds: usize,
}

/// D65 round trip over `count` random linear RGB values.
pub fn round_trip(u: &dyn Uplifter, space: &RgbSpace, count: usize, seed: u64) -> RoundTrip {
    let pts = random_rgb(count, seed);
    let res: Vec<(f64, f32, f32)> = pts
        .par_iter()
        .map(|&rgb| {
            let mut s = [0f32; N_SAMPLES];
            u.uplift_linear(rgb, &mut s);
            let want = space.lab_of_rgb(glam::DVec3::from_array(rgb));
            let got = space.light.lab_f32(&s);
            let lo = s.iter().cloned().fold(f32::INFINITY, f32::min);
            let hi = s.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
            (delta_e2000(want, got), lo, hi)
        })
        .collect();
    RoundTrip {
        delta_e2000: Stats::of(res.iter().map(|r| r.0).collect()),
        min_reflectance: res.iter().map(|r| r.1).fold(f32::INFINITY, f32::min),
        max_reflectance: res.iter().map(|r| r.2).fold(f32::NEG_INFINITY, f32::max),
        out_of_bounds: res.iter().filter(|r| r.1 < 0.0 || r.2 > 1.0).count(),
    }
}

/// Continuity along random lines: CIEDE2000 under an illuminant between queries `step` apart.
#[derive(Clone, Debug, Serialize)]
pub struct Continuity {
    /// Illuminant of the comparison.
    pub illuminant: String,
    /// Distance between consecutive queries (linear RGB).
    pub step: f64,
    /// Per-step CIEDE2000.
    pub delta_e2000: Stats,
    /// Where the largest step starts.
    pub worst_at: [f64; 3],
}

/// Walks `lines` random lines through the cube in steps of `step` and measures each step.
pub fn continuity(
    u: &dyn Uplifter,
    judge: &Colorimeter,
    lines: usize,
    step: f64,
    seed: u64,
) -> Continuity {
    let mut rng = Pcg64::seed_from_u64(seed);
    let lines: Vec<([f64; 3], [f64; 3])> = (0..lines)
        .map(|_| {
            let a: [f64; 3] = [rng.random(), rng.random(), rng.random()];
            let b: [f64; 3] = [rng.random(), rng.random(), rng.random()];
            (a, b)
        })
        .collect();
    let steps: Vec<(f64, [f64; 3])> = lines
        .par_iter()
        .flat_map_iter(|&(a, b)| {
            // Extend the segment a→b to the cube's faces, then walk it.
            let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt().max(1e-12);
            let dir = d.map(|v| v / len);
            let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
            for i in 0..3 {
                if dir[i].abs() > 1e-12 {
                    let (p, q) = ((0.0 - a[i]) / dir[i], (1.0 - a[i]) / dir[i]);
                    t0 = t0.max(p.min(q));
                    t1 = t1.min(p.max(q));
                }
            }
            let n = ((t1 - t0) / step).floor().max(0.0) as usize;
            let at = |k: usize| {
                std::array::from_fn(|i| (a[i] + dir[i] * (t0 + k as f64 * step)).clamp(0.0, 1.0))
            };
            let mut s = [0f32; N_SAMPLES];
            let lab = |x: [f64; 3], s: &mut [f32; N_SAMPLES]| -> Lab {
                u.uplift_linear(x, s);
                judge.lab_f32(s)
            };
            let mut prev = lab(at(0), &mut s);
            let mut out = Vec::with_capacity(n);
            for k in 1..=n {
                let x = at(k);
                let cur = lab(x, &mut s);
                out.push((delta_e2000(prev, cur), at(k - 1)));
                prev = cur;
            }
            out
        })
        .collect();
    let worst_at = steps
        .iter()
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|s| s.1)
        .unwrap_or_default();
    Continuity {
        illuminant: judge.illuminant.to_string(),
        step,
        delta_e2000: Stats::of(steps.into_iter().map(|s| s.0).collect()),
        worst_at,
    }
}

/// A measured spectrum and the RGB it must come back at.
#[derive(Clone, Copy, Debug)]
pub struct Target<'a> {
    /// Name.
    pub name: &'a str,
    /// Measured reflectance.
    pub measured: &'a Samples,
    /// Its linear RGB.
    pub rgb: [f64; 3],
}

impl Target<'_> {
    /// The same target with every channel moved by `by` (kept inside `[0, 1]`): the round-off
    /// between two colorimetries, at `by = 1e-5`.
    pub fn moved(&self, by: f64) -> Self {
        Target {
            rgb: self.rgb.map(|v| (v + by).clamp(0.0, 1.0)),
            ..*self
        }
    }
}

/// The constraints whose RGB lies inside `space`'s cube, as targets at their RGB.
pub fn in_gamut_targets<'a>(
    space: &RgbSpace,
    constraints: impl IntoIterator<Item = &'a uplift_model::constraints::Constraint>,
) -> Vec<Target<'a>> {
    constraints
        .into_iter()
        .filter_map(|c| {
            let rgb =
                uplift_spectral::colour::check_rgb(space.rgb(&c.reflectance).to_array()).ok()?;
            Some(Target {
                name: &c.name,
                measured: &c.reflectance,
                rgb,
            })
        })
        .collect()
}

/// Reproduction of measured spectra under one illuminant.
#[derive(Clone, Debug, Serialize)]
pub struct Reproduction {
    /// Illuminant.
    pub illuminant: String,
    /// ΔE76 between measured and uplifted, at the exact RGB.
    pub delta_e76: Stats,
    /// CIEDE2000, exact RGB.
    pub delta_e2000: Stats,
    /// ΔE76 with the RGB rounded to 8-bit sRGB.
    pub delta_e76_8bit: Stats,
    /// CIEDE2000 with the RGB rounded to 8-bit sRGB.
    pub delta_e2000_8bit: Stats,
    /// Name of the worst constraint (ΔE76, exact).
    pub worst: String,
}

/// How well `u` returns each target's measured spectrum at its RGB, per illuminant.
pub fn reproduction(
    u: &dyn Uplifter,
    targets: &[Target],
    judges: &[Colorimeter],
) -> Vec<Reproduction> {
    let spectra: Vec<([f32; N_SAMPLES], [f32; N_SAMPLES])> = targets
        .par_iter()
        .map(|t| {
            let (mut a, mut b) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
            u.uplift_linear(t.rgb, &mut a);
            u.uplift_srgb8(to_srgb8(glam::DVec3::from_array(t.rgb)), &mut b);
            (a, b)
        })
        .collect();
    judges
        .par_iter()
        .map(|j| {
            let mut e76 = vec![];
            let mut e00 = vec![];
            let mut e76q = vec![];
            let mut e00q = vec![];
            for (t, (a, b)) in targets.iter().zip(&spectra) {
                let m = j.lab(t.measured);
                let (la, lb) = (j.lab_f32(a), j.lab_f32(b));
                e76.push(delta_e76(m, la));
                e00.push(delta_e2000(m, la));
                e76q.push(delta_e76(m, lb));
                e00q.push(delta_e2000(m, lb));
            }
            let worst = e76
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(b.1))
                .map(|(i, _)| targets[i].name.to_string())
                .unwrap_or_default();
            Reproduction {
                illuminant: j.illuminant.to_string(),
                delta_e76: Stats::of(e76),
                delta_e2000: Stats::of(e00),
                delta_e76_8bit: Stats::of(e76q),
                delta_e2000_8bit: Stats::of(e00q),
                worst,
            }
        })
        .collect()
}

impl Uplifter for uplift_sigmoid::SigmoidTable {
    fn uplift_linear(&self, rgb: [f64; 3], out: &mut [f32; N_SAMPLES]) {
        self.eval_into(rgb, out);
    }
}

/// The offsets of the robustness curve: 0 to one 8-bit step (linear RGB, Euclidean).
pub const ROBUSTNESS_OFFSETS: [f64; 6] = [0.0, 0.0005, 0.001, 0.002, 0.003, 1.0 / 255.0];

/// ΔE76 of queries near a constraint, against the measured spectrum and against the
/// constraint's own metameric family at the queried RGB (what a perfect field around a lone
/// constraint returns: `S + W Gᵀ (G W Gᵀ)⁻¹ (x − p)`, `W = S(1 − S)`, see [`uplift_model::family`]).
#[derive(Clone, Debug, Serialize)]
pub struct Neighbourhood {
    /// What was queried.
    pub query: String,
    /// Against the measured spectrum.
    pub vs_measured: Stats,
    /// Against the constraint's own family at the queried RGB.
    pub vs_own_family: Stats,
    /// The same, over the queries nearer their own constraint than half the distance to the
    /// nearest other one (so certainly in its neighbourhood, not a neighbour's).
    pub vs_own_family_nearer: Stats,
    /// The constraint with the largest difference from its own family.
    pub worst: String,
}

/// How the uplift behaves next to its constraints, under one illuminant.
#[derive(Clone, Debug, Serialize)]
pub struct Robustness {
    /// Illuminant of the comparison.
    pub illuminant: String,
    /// RGB moved by each of [`ROBUSTNESS_OFFSETS`] in a random direction (fixed seed).
    pub offsets: Vec<(f64, Neighbourhood)>,
    /// The constraint as an 8-bit sRGB texel decoded to linear float (what renderers pass).
    pub texel_decoded: Neighbourhood,
    /// The same texel through the 8-bit entry point ([`Uplifter::uplift_srgb8`]).
    pub texel_srgb8: Neighbourhood,
}

/// Euclidean distance from each target's RGB to the nearest other's (∞ when alone), by a sweep
/// along red.
pub fn nearest_distances(targets: &[Target]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..targets.len()).collect();
    order.sort_by(|&a, &b| targets[a].rgb[0].total_cmp(&targets[b].rgb[0]));
    let p: Vec<glam::DVec3> = targets
        .iter()
        .map(|t| glam::DVec3::from_array(t.rgb))
        .collect();
    (0..order.len())
        .into_par_iter()
        .map(|i| {
            let a = order[i];
            let mut best = f64::INFINITY;
            for &b in &order[i + 1..] {
                if p[b].x - p[a].x >= best {
                    break;
                }
                best = best.min((p[a] - p[b]).length());
            }
            for &b in order[..i].iter().rev() {
                if p[a].x - p[b].x >= best {
                    break;
                }
                best = best.min((p[a] - p[b]).length());
            }
            (a, best)
        })
        .collect::<Vec<_>>()
        .into_iter()
        .fold(vec![f64::INFINITY; targets.len()], |mut acc, (k, d)| {
            acc[k] = d;
            acc
        })
}

/// A random direction of length `r`, from a fixed stream.
fn random_offset(rng: &mut Pcg64, r: f64) -> glam::DVec3 {
    loop {
        let v = glam::DVec3::new(
            rng.random::<f64>() * 2.0 - 1.0,
            rng.random::<f64>() * 2.0 - 1.0,
            rng.random::<f64>() * 2.0 - 1.0,
        );
        let l = v.length();
        if l > 1e-3 && l <= 1.0 {
            return v * (r / l);
        }
    }
}

/// Measures the neighbourhoods of `targets`: random offsets, 8-bit texels both ways.
pub fn robustness(
    u: &dyn Uplifter,
    space: &RgbSpace,
    targets: &[Target],
    judge: &Colorimeter,
    seed: u64,
) -> Robustness {
    use uplift_model::family::Family;
    let families: Vec<Family> = targets
        .par_iter()
        .map(|t| {
            let mut f = Family::new(space, t.measured);
            f.p = glam::DVec3::from_array(t.rgb);
            f
        })
        .collect();
    let measured: Vec<Lab> = targets.iter().map(|t| judge.lab(t.measured)).collect();
    let nearest = nearest_distances(targets);
    // One query per target: its RGB, and how it is asked.
    enum Ask {
        Linear([f64; 3]),
        Srgb8([u8; 3]),
    }
    let measure = |label: String, asks: Vec<Ask>| -> Neighbourhood {
        let res: Vec<(f64, f64, bool)> = asks
            .par_iter()
            .enumerate()
            .map(|(k, ask)| {
                let mut s = [0f32; N_SAMPLES];
                let x = match *ask {
                    Ask::Linear(x) => {
                        u.uplift_linear(x, &mut s);
                        x
                    }
                    Ask::Srgb8(q) => {
                        u.uplift_srgb8(q, &mut s);
                        q.map(|v| uplift_spectral::colour::srgb_decode(v as f64 / 255.0))
                    }
                };
                let got = judge.lab_f32(&s);
                let x = glam::DVec3::from_array(x);
                let own = judge.lab(&families[k].at(x));
                let nearer = (x - families[k].p).length() < nearest[k] / 2.0;
                (delta_e76(measured[k], got), delta_e76(own, got), nearer)
            })
            .collect();
        let worst = res
            .iter()
            .enumerate()
            .max_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
            .map(|(i, _)| targets[i].name.to_string())
            .unwrap_or_default();
        Neighbourhood {
            query: label,
            vs_measured: Stats::of(res.iter().map(|r| r.0).collect()),
            vs_own_family: Stats::of(res.iter().map(|r| r.1).collect()),
            vs_own_family_nearer: Stats::of(res.iter().filter(|r| r.2).map(|r| r.1).collect()),
            worst,
        }
    };
    let mut rng = Pcg64::seed_from_u64(seed);
    let offsets = ROBUSTNESS_OFFSETS
        .iter()
        .map(|&r| {
            let asks = targets
                .iter()
                .map(|t| {
                    let x = glam::DVec3::from_array(t.rgb) + random_offset(&mut rng, r);
                    Ask::Linear(x.clamp(glam::DVec3::ZERO, glam::DVec3::ONE).to_array())
                })
                .collect();
            (r, measure(format!("offset {r:.4}"), asks))
        })
        .collect();
    let texels: Vec<[u8; 3]> = targets
        .iter()
        .map(|t| to_srgb8(glam::DVec3::from_array(t.rgb)))
        .collect();
    let decoded = texels
        .iter()
        .map(|q| Ask::Linear(q.map(|v| uplift_spectral::colour::srgb_decode(v as f64 / 255.0))))
        .collect();
    let through = texels.iter().map(|&q| Ask::Srgb8(q)).collect();
    Robustness {
        illuminant: judge.illuminant.to_string(),
        offsets,
        texel_decoded: measure("8-bit texel decoded to float".into(), decoded),
        texel_srgb8: measure("8-bit texel through srgb8".into(), through),
    }
}
