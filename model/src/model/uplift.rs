//! Queries: linear RGB or an 8-bit sRGB texel → the spectrum on the standard grid, and the
//! 8-bit snap table that lets texels of a constraint's rounded RGB uplift into its family.

use super::loaded::Model;
use super::report::RoundingCollision;
use super::types::Hit;
use crate::hash::KeyMap;
use glam::DVec3;
use std::collections::{BTreeMap, HashMap};
use uplift_spectral::colour::{check_rgb, srgb_decode, srgb_encode, RgbError};
use uplift_spectral::spectrum::N_SAMPLES;

impl Model {
    /// Linear RGB → spectrum on the standard grid (into `out`); RGB must be in `[0, 1]`.
    /// [`Model::fetch`] then [`super::Lookup::eval_grid`].
    #[inline]
    pub fn uplift(&self, rgb: [f64; 3], out: &mut [f32; N_SAMPLES]) -> Hit {
        if let Some(field) = &self.direct {
            return self.uplift_direct(field, rgb, out);
        }
        let lookup = self.fetch(rgb);
        lookup.eval_grid(out);
        lookup.hit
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
    /// [`Model::fetch_srgb8`] then [`super::Lookup::eval_grid`].
    pub fn uplift_srgb8(&self, q: [u8; 3], out: &mut [f32; N_SAMPLES]) -> Hit {
        let lookup = self.fetch_srgb8(q);
        lookup.eval_grid(out);
        lookup.hit
    }
}

/// Rounds a linear RGB to 8-bit sRGB.
pub fn to_srgb8(p: DVec3) -> [u8; 3] {
    p.to_array()
        .map(|v| (srgb_encode(v.clamp(0.0, 1.0)) * 255.0).round() as u8)
}

/// 8-bit sRGB value → constraint honoured there (the nearest when several round to it).
pub(super) fn snap_table(model: &Model) -> KeyMap<[u8; 3], u32> {
    let mut best: HashMap<[u8; 3], (u32, f64)> = HashMap::new();
    for (k, c) in model.data.constraints.iter().enumerate() {
        let p = DVec3::from_array(c.rgb);
        let q = to_srgb8(p);
        let centre = DVec3::from_array(q.map(|v| srgb_decode(v as f64 / 255.0)));
        let d = (p - centre).length();
        let e = best.entry(q).or_insert((k as u32, d));
        if d < e.1 {
            *e = (k as u32, d);
        }
    }
    best.into_iter().map(|(q, (k, _))| (q, k)).collect()
}

pub(super) fn find_rounding_collisions(model: &mut Model) {
    let mut groups: BTreeMap<[u8; 3], Vec<u32>> = BTreeMap::new();
    for (k, c) in model.data.constraints.iter().enumerate() {
        groups
            .entry(to_srgb8(DVec3::from_array(c.rgb)))
            .or_default()
            .push(k as u32);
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
