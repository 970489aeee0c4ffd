//! A direct field as a model file stores it (`DFLD`, beside `TABL`: [`crate::model::FileForm`]),
//! so a load reads its families and index instead of building them (2.2 s for the 20,000-swatch
//! library on 2 cores). Little-endian, in the order the field holds them:
//!
//! ```text
//! DFLD = constraints u64 | narrow u8 | order (u32) | sites (3 f32 + f32) | leaf shifts (u8)
//!        | families (3 f64 + 81 f32 + 9 f32) | cells u64 + (u64) | overflow u64 + (u16 or u32)
//!        | occupied u64 + (u64)
//! ```
//!
//! Read back only when every index is in bounds and every count agrees, so a file cannot make a
//! query read outside the field; the numbers themselves are the payload CRC's to guard.

use super::super::index::{Index, Site, INDEX_DEPTH, INLINE};
use super::DirectField;
use crate::family::{CompactFamily, WeightRows};
use crate::lattice::MAX_DEPTH;
use crate::model::file::{put_f64, put_u32, put_u64, Reader};
use crate::model::memory::huge_table;
use crate::model::types::ModelError;
use glam::DVec3;
use uplift_spectral::colour::RgbSpace;
use uplift_spectral::spectrum::N_SAMPLES;

impl DirectField {
    /// Appends this field's stored form to `out`.
    pub(in crate::model) fn write(&self, out: &mut Vec<u8>) {
        let f32s = |out: &mut Vec<u8>, v: &[f32]| v.iter().for_each(|x| put_u32(out, x.to_bits()));
        put_u64(out, self.order.len() as u64);
        out.push(u8::from(matches!(self.index, Index::Narrow { .. })));
        self.order.iter().for_each(|&k| put_u32(out, k));
        for s in &self.sites {
            let (p, r) = s.raw();
            f32s(out, &p);
            f32s(out, &[r]);
        }
        out.extend_from_slice(&self.leaf_shifts);
        for m in &self.members {
            let (p, s, a_inv) = m.to_raw();
            p.to_array().iter().for_each(|&v| put_f64(out, v));
            f32s(out, s);
            f32s(out, a_inv.as_flattened());
        }
        let (cells, overflow_len) = match &self.index {
            Index::Narrow { cells, overflow } => (cells, overflow.len()),
            Index::Wide { cells, overflow } => (cells, overflow.len()),
        };
        put_u64(out, cells.len() as u64);
        cells.iter().for_each(|&c| put_u64(out, c));
        put_u64(out, overflow_len as u64);
        match &self.index {
            Index::Narrow { overflow, .. } => {
                overflow.iter().for_each(|v| out.extend(v.to_le_bytes()))
            }
            Index::Wide { overflow, .. } => overflow.iter().for_each(|&v| put_u32(out, v)),
        }
        put_u64(out, self.occupied.len() as u64);
        self.occupied.iter().for_each(|&o| put_u64(out, o));
    }

    /// The field stored in `body` for `constraints` constraints of `space`; an error when it
    /// is cut or inconsistent.
    pub(in crate::model) fn read(
        body: &[u8],
        space: &RgbSpace,
        constraints: usize,
    ) -> Result<DirectField, ModelError> {
        let bad = |m: &str| ModelError::Inconsistent(format!("DFLD: {m}"));
        let mut r = Reader::new(body);
        let n = r.u64()?;
        if n != constraints as u64 {
            return Err(bad("another number of constraints"));
        }
        let narrow = match r.u8()? {
            0 => false,
            1 if n < 1 << 16 => true,
            _ => return Err(bad("unknown index kind")),
        };
        let n = constraints;
        let order = (0..n).map(|_| r.u32()).collect::<Result<Vec<_>, _>>()?;
        let mut rank = vec![u32::MAX; n];
        for (i, &k) in order.iter().enumerate() {
            match rank.get_mut(k as usize) {
                Some(slot) if *slot == u32::MAX => *slot = i as u32,
                _ => return Err(bad("the order is not a permutation")),
            }
        }
        let f32v = |r: &mut Reader| r.u32().map(f32::from_bits);
        let mut sites = Vec::with_capacity(n);
        for _ in 0..n {
            let p = [f32v(&mut r)?, f32v(&mut r)?, f32v(&mut r)?];
            sites.push(Site::from_raw(p, f32v(&mut r)?));
        }
        let leaf_shifts = r.take(n)?.to_vec();
        if leaf_shifts.iter().any(|&s| s as u32 > MAX_DEPTH) {
            return Err(bad("a leaf deeper than the lattice"));
        }
        let mut members = Vec::with_capacity(n);
        for _ in 0..n {
            let p = DVec3::new(r.f64()?, r.f64()?, r.f64()?);
            let mut s = [0f32; N_SAMPLES];
            for v in &mut s {
                *v = f32v(&mut r)?;
            }
            let mut a_inv = [[0f32; 3]; 3];
            for v in a_inv.as_flattened_mut() {
                *v = f32v(&mut r)?;
            }
            members.push(CompactFamily::from_raw(p, s, a_inv));
        }
        let fine = 1usize << (3 * INDEX_DEPTH);
        if r.u64()? != fine as u64 {
            return Err(bad("an index of another size"));
        }
        let le64 = |b: &[u8], i: usize| u64::from_le_bytes(std::array::from_fn(|j| b[8 * i + j]));
        let cell_bytes = r.take(8 * fine)?;
        let cells = huge_table(fine, |i| le64(cell_bytes, i));
        let width = if narrow { 2 } else { 4 };
        let overflow_len = r.count_u64(width)?;
        let overflow_bytes = r.take(width * overflow_len)?;
        let entry = |i: usize| match narrow {
            true => u16::from_le_bytes([overflow_bytes[2 * i], overflow_bytes[2 * i + 1]]) as u32,
            false => u32::from_le_bytes(std::array::from_fn(|j| overflow_bytes[4 * i + j])),
        };
        if r.count_u64(8)? != fine / 64 {
            return Err(bad("an occupancy map of another size"));
        }
        let occupied_bytes = r.take(fine / 8)?;
        let occupied: Vec<u64> = (0..fine / 64).map(|i| le64(occupied_bytes, i)).collect();
        r.finish("DFLD")?;
        // Every candidate a constraint, every list inside the overflow, the map as the counts.
        if (0..overflow_len).any(|i| entry(i) as usize >= n) {
            return Err(bad("a candidate that is no constraint"));
        }
        let count_mask = if narrow { 0xffff } else { 0xffff_ffff };
        for (i, &c) in cells.iter().enumerate() {
            let count = (c & count_mask) as usize;
            let inside = if narrow && count <= INLINE {
                (0..count).all(|j| ((c >> (16 * (j + 1))) as u16 as usize) < n)
            } else {
                ((c >> 32) as usize).saturating_add(count) <= overflow_len
            };
            let marked = (occupied[i / 64] >> (i % 64)) & 1 == 1;
            if !inside || marked != (count > 0) {
                return Err(bad("an index cell out of bounds"));
            }
        }
        let index = match narrow {
            true => Index::Narrow {
                cells,
                overflow: huge_table(overflow_len, |i| entry(i) as u16),
            },
            false => Index::Wide {
                cells,
                overflow: huge_table(overflow_len, entry),
            },
        };
        Ok(DirectField {
            order,
            rank,
            sites,
            leaf_shifts,
            members,
            weights: WeightRows::new(space),
            index,
            occupied,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::family::Family;
    use crate::model::direct::field::Swatch;
    use uplift_spectral::colour::Gamut;

    fn field(count: usize) -> (RgbSpace, DirectField) {
        let space = RgbSpace::new(Gamut::Srgb);
        let swatches = (0..count)
            .map(|i| {
                let t = i as f64 / count as f64;
                let s: [f64; N_SAMPLES] = std::array::from_fn(|l| {
                    0.2 + 0.6 * ((l as f64 / 9.0 + 7.0 * t).sin() * 0.5 + 0.5)
                });
                let f = Family::new(&space, &s);
                Swatch::new(&space, &f, 0.05, 9)
            })
            .collect();
        let f = DirectField::new(&space, swatches);
        (space, f)
    }

    #[test]
    fn a_stored_field_reads_back_the_same() {
        let (space, f) = field(40);
        let mut bytes = Vec::new();
        f.write(&mut bytes);
        let back = DirectField::read(&bytes, &space, 40).expect("reads");
        let mut again = Vec::new();
        back.write(&mut again);
        assert!(again == bytes);
        let (mut a, mut b) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
        for i in 0..500 {
            let x = [i % 8, (i / 8) % 8, i / 64].map(|v| v as f64 / 7.0);
            let ha = f.eval(x, |s| s.fill(0.5), &mut a);
            let hb = back.eval(x, |s| s.fill(0.5), &mut b);
            assert_eq!((ha, a), (hb, b), "{x:?}");
        }
    }

    #[test]
    fn a_cut_or_out_of_bounds_field_is_refused() {
        let (space, f) = field(40);
        let mut bytes = Vec::new();
        f.write(&mut bytes);
        assert!(DirectField::read(&bytes, &space, 41).is_err());
        for keep in [0, 8, 9, 100, bytes.len() / 2, bytes.len() - 1] {
            assert!(
                DirectField::read(&bytes[..keep], &space, 40).is_err(),
                "{keep}"
            );
        }
        // The first order entry made a constraint that does not exist.
        let mut bad = bytes.clone();
        bad[9..13].copy_from_slice(&40u32.to_le_bytes());
        assert!(DirectField::read(&bad, &space, 40).is_err());
        // A cell's count raised past what it lists.
        let cells_at = 9 + 40 * (4 + 16 + 1 + 24 + 4 * (N_SAMPLES + 9)) + 8;
        let mut bad = bytes.clone();
        for c in 0..1 << 21 {
            let at = cells_at + 8 * c;
            let v = u64::from_le_bytes(bad[at..at + 8].try_into().unwrap());
            if v & 0xffff > 0 {
                bad[at..at + 8].copy_from_slice(&(v | 0xff00).to_le_bytes());
                break;
            }
        }
        assert!(DirectField::read(&bad, &space, 40).is_err());
    }
}
