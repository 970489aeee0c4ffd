//! Probe of a tree-free constraint field: the field evaluated at the query point from the
//! constraints near it, instead of sampled on the graded octree's vertices and interpolated.
//! Not the product's field; a measured candidate for libraries of 10,000s of swatches, where the
//! graded tree needs 6.5 M vertices (1.05 GB of cached spectra, a 3-minute fit).
//!
//! `value(x) = (1 − T) b(x) + T Σ φ_k F_k(x)`,   `T = max_k K_k`,   `φ_k = ψ_k / Σ_j ψ_j`,
//! `ψ_k = 1 − smoothstep((e_k / e_min − 1) / (T_MAX − 1))`,   `e_k = d_k / K_k^a`,
//!
//! with `b` the base field (a model fitted without constraints), `F_k` constraint k's metameric
//! family, `d_k = |x − p_k|∞`, `K_k = support(d_k, r_k)` and `r_k = min(influence, r_valid,k)`,
//! where `r_valid,k` is the L∞ radius within which `F_k` stays in `[0, 1]` (closed form, `F_k`
//! being affine: `min_i min(S_i, 1 − S_i) / Σ_j |D_j,i|`). Only constraints nearly as near as
//! the nearest share a point, so close to a chip its own family holds exactly; every term has RGB
//! `x` and lies in `[0, 1]`, so the value does too, and every weight is continuous in `x`.
//! The candidates come from a uniform grid of cells listing the supports that reach them (a
//! probe: a product index would keep only the candidates the ratio rule can admit).
//!
//! `cargo run --release -p octree --example field_probe -- [munsell | library [COUNT]]`
//! prints, per illuminant, exact-RGB reproduction, the robustness figures of `uplift eval`,
//! continuity along random lines, and the D65 round trip.

use formats::{builtin, merge};
use glam::DVec3;
use octree::colour::{Colorimeter, Gamut, Illuminant, RgbSpace};
use octree::evaluate::{
    continuity, in_gamut_targets, reproduction, robustness, round_trip, synthetic_library, Target,
    Uplifter,
};
use octree::family::Family;
use octree::model::{to_srgb8, FitConfig, Model};
use octree::spectrum::{Samples, N_SAMPLES};
use std::collections::HashMap;
use std::time::Instant;

/// Ratio to the nearest effective distance beyond which a constraint takes no share.
const T_MAX: f64 = 2.0;
/// Power of the support in the effective distance `e_k = d_k / K_k^a`: below 1 it widens the
/// hand-over at a support's edge (continuity 0.99 at `a = 0.5` against 1.10 at 1, Munsell).
const SUPPORT_POWER: f64 = 0.5;
const CELL: f64 = 1.0 / 32.0;

struct Field {
    base: Model,
    fams: Vec<Family>,
    radius: Vec<f64>,
    grid: HashMap<[i32; 3], Vec<u32>>,
    snap: HashMap<[u8; 3], u32>,
}

fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

fn support(d: f64, r: f64) -> f64 {
    smoothstep(2.0 * (1.0 - d / r))
}

fn valid_radius(f: &Family) -> f64 {
    let mut r = f64::INFINITY;
    for i in 0..N_SAMPLES {
        let spread: f64 = (0..3).map(|j| f.d[j][i].abs()).sum();
        if spread > 0.0 {
            let room = f.s[i].min(1.0 - f.s[i]).max(0.0);
            r = r.min(room / spread);
        }
    }
    r
}

impl Field {
    fn new(base: Model, space: &RgbSpace, targets: &[Target], influence: f64) -> Field {
        let fams: Vec<Family> = targets
            .iter()
            .map(|t| {
                let mut f = Family::new(space, t.measured);
                f.p = DVec3::from_array(t.rgb);
                f
            })
            .collect();
        let radius: Vec<f64> = fams
            .iter()
            .map(|f| valid_radius(f).min(influence))
            .collect();
        let mut grid: HashMap<[i32; 3], Vec<u32>> = HashMap::new();
        for (k, f) in fams.iter().enumerate() {
            let r = radius[k];
            let lo = (f.p - DVec3::splat(r)) / CELL;
            let hi = (f.p + DVec3::splat(r)) / CELL;
            for x in lo.x.floor() as i32..=hi.x.floor() as i32 {
                for y in lo.y.floor() as i32..=hi.y.floor() as i32 {
                    for z in lo.z.floor() as i32..=hi.z.floor() as i32 {
                        grid.entry([x, y, z]).or_default().push(k as u32);
                    }
                }
            }
        }
        let mut snap = HashMap::new();
        for (k, f) in fams.iter().enumerate() {
            snap.entry(to_srgb8(f.p)).or_insert(k as u32);
        }
        Field {
            base,
            fams,
            radius,
            grid,
            snap,
        }
    }

    /// (k, α_k) of the constraints sharing `x`.
    fn terms(&self, x: DVec3) -> Vec<(u32, f64)> {
        let c = (x / CELL).floor();
        let Some(list) = self.grid.get(&[c.x as i32, c.y as i32, c.z as i32]) else {
            return vec![];
        };
        let mut near: Vec<(u32, f64, f64)> = vec![]; // k, K, e
        for &k in list {
            let d = (x - self.fams[k as usize].p).abs().max_element();
            if d == 0.0 {
                return vec![(k, 1.0)];
            }
            let kk = support(d, self.radius[k as usize]);
            if kk > 0.0 {
                near.push((k, kk, d / kk.powf(SUPPORT_POWER)));
            }
        }
        let e_min = near.iter().map(|n| n.2).fold(f64::INFINITY, f64::min);
        let psi: Vec<f64> = near
            .iter()
            .map(|n| 1.0 - smoothstep((n.2 / e_min - 1.0) / (T_MAX - 1.0)))
            .collect();
        let total: f64 = psi.iter().sum();
        let cover = near.iter().map(|n| n.1).fold(0.0, f64::max);
        near.iter()
            .zip(psi)
            .filter(|(_, p)| *p > 0.0)
            .map(|(n, p)| (n.0, cover * p / total))
            .collect()
    }

    fn value(&self, x: DVec3) -> Samples {
        let mut b32 = [0f32; N_SAMPLES];
        self.base.uplift(x.to_array(), &mut b32);
        let terms = self.terms(x);
        let a: f64 = terms.iter().map(|t| t.1).sum();
        let mut v: Samples = std::array::from_fn(|i| (1.0 - a) * b32[i] as f64);
        for (k, alpha) in terms {
            let f = self.fams[k as usize].at(x);
            for i in 0..N_SAMPLES {
                v[i] += alpha * f[i];
            }
        }
        v
    }
}

impl Uplifter for Field {
    fn uplift_linear(&self, rgb: [f64; 3], out: &mut [f32; N_SAMPLES]) {
        let v = self.value(DVec3::from_array(rgb));
        for i in 0..N_SAMPLES {
            out[i] = v[i] as f32;
        }
    }
    fn uplift_srgb8(&self, q: [u8; 3], out: &mut [f32; N_SAMPLES]) {
        let x = q.map(|v| octree::colour::srgb_decode(v as f64 / 255.0));
        let v = self.value(DVec3::from_array(x));
        let v = match self.snap.get(&q) {
            Some(&k) => {
                octree::family::bounded_mix(&v, &self.fams[k as usize].at(DVec3::from_array(x))).0
            }
            None => v,
        };
        for i in 0..N_SAMPLES {
            out[i] = v[i] as f32;
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let space = RgbSpace::new(Gamut::Srgb);
    let library;
    let chips;
    let targets: Vec<Target> = match args.first().map(String::as_str) {
        Some("library") => {
            let n = args
                .get(1)
                .map(|a| a.parse())
                .transpose()?
                .unwrap_or(20_000);
            library = synthetic_library(n, 2026);
            in_gamut_targets(&space, &library)
        }
        _ => {
            let (c, report) = builtin("munsell")?;
            chips = merge(vec![(c, report)]).0;
            in_gamut_targets(&space, &chips)
        }
    };
    let t = Instant::now();
    let base = Model::fit(&FitConfig::default(), &[], &|_, _, _| {})?;
    let base_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let field = Field::new(base, &space, &targets, 1.0 / 16.0);
    let build_s = t.elapsed().as_secs_f64();
    let mut r: Vec<f64> = field.radius.clone();
    r.sort_by(f64::total_cmp);
    let q = |f: f64| r[((r.len() - 1) as f64 * f) as usize];
    let entries: usize = field.grid.values().map(Vec::len).sum();
    println!(
        "{} targets; base fit {base_s:.1} s, field {build_s:.2} s; radius min {:.4} p1 {:.4} p10 {:.4} median {:.4}; grid cells {} entries {} (max {})",
        targets.len(),
        q(0.0),
        q(0.01),
        q(0.1),
        q(0.5),
        field.grid.len(),
        entries,
        field.grid.values().map(Vec::len).max().unwrap_or(0)
    );
    for ill in ["FL11", "F3.7", "LED-RGB1"] {
        let judge = Colorimeter::new(&Illuminant::by_name(ill)?);
        let e = &reproduction(&field, &targets, std::slice::from_ref(&judge))[0];
        println!(
            "{ill}: exact avg {:.4} max {:.4}; srgb8 max {:.3}",
            e.delta_e76.avg, e.delta_e76.max, e.delta_e76_8bit.max
        );
        let rb = robustness(&field, &space, &targets, &judge, 3);
        for (off, n) in &rb.offsets {
            println!(
                "  offset {off:.4}: vs measured avg {:.3} max {:.3}; own family p99 {:.3} max {:.3}; nearer max {:.3}",
                n.vs_measured.avg, n.vs_measured.max, n.vs_own_family.p99, n.vs_own_family.max, n.vs_own_family_nearer.max
            );
        }
        for n in [&rb.texel_decoded, &rb.texel_srgb8] {
            println!(
                "  {}: vs measured avg {:.3} max {:.3} ({} > 1); own family p99 {:.3} max {:.3} (worst {}); nearer max {:.3}",
                n.query, n.vs_measured.avg, n.vs_measured.max, n.vs_measured.above_1, n.vs_own_family.p99, n.vs_own_family.max, n.worst, n.vs_own_family_nearer.max
            );
        }
        if ill == "FL11" {
            let c = continuity(&field, &judge, 300, 1.0 / 1024.0, 7);
            println!(
                "  continuity 1/1024: max {:.3} p99 {:.3} at {:?}",
                c.delta_e2000.max, c.delta_e2000.p99, c.worst_at
            );
        }
    }
    let rt = round_trip(&field, &space, 20_000, 11);
    println!(
        "D65 round trip max {:.2e}; reflectance {:.4}..{:.4}, {} out of bounds",
        rt.delta_e2000.max, rt.min_reflectance, rt.max_reflectance, rt.out_of_bounds
    );
    Ok(())
}
