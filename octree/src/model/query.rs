//! Queries: linear RGB or an 8-bit sRGB texel → the spectrum on the standard grid, and the
//! 8-bit snap table that lets texels of a constraint's rounded RGB uplift into its family.

use super::build::blend8;
use super::config::OutsidePolicy;
use super::report::RoundingCollision;
use super::{Hit, Model, NONE, UNMODELLED};
use crate::colour::{check_rgb, srgb_decode, srgb_encode, RgbError};
use crate::family::bounded_mix;
use crate::spectrum::{Samples, N_SAMPLES};
use crate::tree::trilinear_weights;
use glam::DVec3;
use std::collections::{BTreeMap, HashMap};

impl Model {
    /// Linear RGB → spectrum on the standard grid (into `out`); RGB must be in `[0, 1]`.
    #[inline]
    pub fn uplift(&self, rgb: [f64; 3], out: &mut [f32; N_SAMPLES]) -> Hit {
        let loc = self.tree.locate(rgb);
        let k = self.leaf_constraint[loc.leaf as usize];
        if k == UNMODELLED {
            return self.outside(rgb, out);
        }
        let leaf = &self.tree.leaves()[loc.leaf as usize];
        blend8(&self.spectra, &leaf.corners, &trilinear_weights(loc.t), out);
        Hit {
            constraint: (k != NONE).then_some(k),
            modelled: true,
        }
    }

    /// Checked form of [`Model::uplift`]: rejects NaN and values outside `[0, 1]`.
    pub fn uplift_checked(
        &self,
        rgb: [f64; 3],
        out: &mut [f32; N_SAMPLES],
    ) -> Result<Hit, RgbError> {
        Ok(self.uplift(check_rgb(rgb)?, out))
    }

    /// An 8-bit sRGB texel → spectrum. A texel whose value is a constraint's rounded RGB uplifts
    /// into that constraint's metameric family (as far as it stays a valid reflectance there).
    pub fn uplift_srgb8(&self, q: [u8; 3], out: &mut [f32; N_SAMPLES]) -> Hit {
        let x = q.map(|v| srgb_decode(v as f64 / 255.0));
        let hit = self.uplift(x, out);
        let Some(&k) = self.snap.get(&q).filter(|_| hit.modelled) else {
            return hit;
        };
        let here: Samples = std::array::from_fn(|i| out[i] as f64);
        let (mixed, _) = bounded_mix(&here, &self.families[k as usize].at(DVec3::from_array(x)));
        for (o, v) in out.iter_mut().zip(mixed) {
            *o = v as f32;
        }
        Hit {
            constraint: Some(k),
            modelled: true,
        }
    }

    /// The answer outside a scene model's region, by its [`OutsidePolicy`].
    #[cold]
    fn outside(&self, rgb: [f64; 3], out: &mut [f32; N_SAMPLES]) -> Hit {
        match self.data.outside {
            OutsidePolicy::Sigmoid => {
                let (sig, _) =
                    crate::sigmoid::fit_sigmoid(&self.space, DVec3::from_array(rgb), [0.0; 3]);
                for (o, v) in out.iter_mut().zip(sig.eval_grid()) {
                    *o = v as f32;
                }
            }
            OutsidePolicy::Error => out.fill(0.0),
        }
        Hit {
            constraint: None,
            modelled: false,
        }
    }
}

/// Rounds a linear RGB to 8-bit sRGB.
pub fn to_srgb8(p: DVec3) -> [u8; 3] {
    p.to_array()
        .map(|v| (srgb_encode(v.clamp(0.0, 1.0)) * 255.0).round() as u8)
}

/// 8-bit sRGB value → constraint honoured there (the nearest when several round to it).
pub(super) fn snap_table(model: &Model) -> HashMap<[u8; 3], u32> {
    let mut best: HashMap<[u8; 3], (u32, f64)> = HashMap::new();
    for (k, f) in model.families.iter().enumerate() {
        let q = to_srgb8(f.p);
        let centre = DVec3::from_array(q.map(|v| srgb_decode(v as f64 / 255.0)));
        let d = (f.p - centre).length();
        let e = best.entry(q).or_insert((k as u32, d));
        if d < e.1 {
            *e = (k as u32, d);
        }
    }
    best.into_iter().map(|(q, (k, _))| (q, k)).collect()
}

pub(super) fn find_rounding_collisions(model: &mut Model) {
    let mut groups: BTreeMap<[u8; 3], Vec<u32>> = BTreeMap::new();
    for (k, f) in model.families.iter().enumerate() {
        groups.entry(to_srgb8(f.p)).or_default().push(k as u32);
    }
    let names = |k: u32| model.data.constraints[k as usize].name.clone();
    let collisions = groups
        .into_iter()
        .filter(|(_, ks)| ks.len() > 1)
        .map(|(q, ks)| RoundingCollision {
            rgb8: q,
            names: ks.iter().map(|&k| names(k)).collect(),
            honoured: model.snap.get(&q).map(|&k| names(k)).unwrap_or_default(),
        })
        .collect();
    model.data.report.rounding_collisions = collisions;
}
