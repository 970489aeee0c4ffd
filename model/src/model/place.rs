//! Placing the constraints: checks (reflectance bounds, gamut), duplicates and true metamers,
//! the depth of each constraint's leaf, its support radius, and its stored representation.

use super::config::{FitConfig, Progress, Stage};
use super::report::{FitReport, Metamer, Rejection};
use super::types::{StoredConstraint, METAMER_DISTANCE};
use crate::constraints::{same_spectrum, Constraint};
use crate::family::{bounded_mix, Family};
use crate::lattice::{cell_box, corner, Lattice, LatticeBox, MAX_DEPTH, SCALE};
use crate::represent::{judges, sufficient};
use glam::DVec3;
use rayon::prelude::*;
use std::collections::HashMap;
use uplift_spectral::colour::{check_rgb, RgbSpace};
use uplift_spectral::spectrum::Samples;

/// A valid, in-gamut constraint being placed.
struct Candidate {
    name: String,
    source: String,
    /// Linear RGB of the measurement.
    p: DVec3,
    measured: Samples,
}

/// A stored spectrum moved within its metameric family onto the measurement's RGB `p`, so the
/// constraint's RGB is exact even when its moments round the shape (as far as `[0, 1]` allows).
pub fn placed_spectrum(space: &RgbSpace, stored: &Samples, p: DVec3) -> Samples {
    let fam = Family::new(space, stored);
    bounded_mix(stored, &fam.at(p)).0
}

/// Where a valid constraint was placed: its RGB, its leaf and its support radius.
#[derive(Clone, Copy, Debug)]
pub struct Placement {
    /// Linear RGB of the measurement.
    pub rgb: DVec3,
    /// The constraint's leaf.
    pub leaf: LatticeBox,
    /// Support radius (a fraction of the cube's edge).
    pub radius: f64,
}

/// Which placed constraints to represent and store, given all of them in order.
pub(super) type Select<'a> = &'a mut dyn FnMut(&[Placement]) -> Vec<bool>;

/// Checks and places the constraints (gamut, duplicates, metamers, leaf depth, radius), then
/// represents those `select` keeps. Placement always uses every valid constraint, so a scene
/// model places the constraints it keeps exactly as the full model does.
pub(super) fn place_constraints(
    config: &FitConfig,
    space: &RgbSpace,
    constraints: &[Constraint],
    report: &mut FitReport,
    progress: Progress,
    select: Select,
) -> Vec<StoredConstraint> {
    let mut kept: Vec<Candidate> = vec![];
    for c in constraints {
        let reject = |reason: String| Rejection {
            name: c.name.clone(),
            reason,
        };
        if let Some((i, v)) = c
            .reflectance
            .iter()
            .enumerate()
            .find(|(_, v)| !(0.0..=1.0).contains(*v))
        {
            report.rejected.push(reject(format!(
                "reflectance {v} at {} nm is not in [0, 1]",
                uplift_spectral::spectrum::wavelength(i)
            )));
            continue;
        }
        let p = space.rgb(&c.reflectance);
        if check_rgb(p.to_array()).is_err() {
            report.rejected.push(reject(format!(
                "outside the {} gamut (linear rgb {:.4} {:.4} {:.4}); a wider gamut keeps it",
                config.gamut.name(),
                p.x,
                p.y,
                p.z
            )));
            continue;
        }
        kept.push(Candidate {
            name: c.name.clone(),
            source: c.source.clone(),
            p,
            measured: c.reflectance,
        });
    }

    // Same RGB: identical spectra merge; different ones are true metamers (keep the preferred,
    // else the first in input order).
    let preferred = |name: &str| config.prefer.iter().any(|p| p == name);
    let mut alive = vec![true; kept.len()];
    let order = spatial_order(&kept);
    for (a_pos, &a) in order.iter().enumerate() {
        for &b in &order[a_pos + 1..] {
            if kept[b].p.x - kept[a].p.x >= METAMER_DISTANCE {
                break;
            }
            if !alive[a] || !alive[b] {
                continue;
            }
            let d = (kept[a].p - kept[b].p).abs().max_element();
            if d < METAMER_DISTANCE {
                let (first, second) = if a < b { (a, b) } else { (b, a) };
                if same_spectrum(&kept[first].measured, &kept[second].measured) {
                    alive[second] = false;
                    report
                        .merged
                        .push((kept[second].name.clone(), kept[first].name.clone()));
                    continue;
                }
                let (keep, drop) = if preferred(&kept[second].name) && !preferred(&kept[first].name)
                {
                    (second, first)
                } else {
                    (first, second)
                };
                alive[drop] = false;
                report.metamers.push(Metamer {
                    kept: kept[keep].name.clone(),
                    dropped: kept[drop].name.clone(),
                    distance: d,
                });
            }
        }
    }
    let kept: Vec<Candidate> = kept
        .into_iter()
        .zip(alive)
        .filter(|(_, a)| *a)
        .map(|(p, _)| p)
        .collect();

    // Leaf depth: the cell holding p must stay clear of every other constraint's cell (h ≤ nn/3),
    // and the measured spectrum's family must be a valid reflectance on the cell's corners.
    let nn = nearest_distances(&kept);
    let depths: Vec<u32> = kept
        .par_iter()
        .zip(&nn)
        .map(|(c, &d)| {
            let fam = Family::new(space, &c.measured);
            let mut depth = config.base_depth;
            while depth < MAX_DEPTH && (1.0 / (1u64 << depth) as f64) > d / 3.0 {
                depth += 1;
            }
            while depth < MAX_DEPTH && !corners_fit(&fam, c.p, depth) {
                depth += 1;
            }
            depth.min(config.max_depth.max(config.base_depth))
        })
        .collect();
    // Depth-limited trees (the regular-grid comparison, the thesis's rule): a voxel holds one
    // seed, so a constraint whose cell an earlier one already seeds is dropped. Seeded voxels may
    // share corners; a shared corner carries one of the families (the thesis stores one
    // representation per seed there and picks by entry at render time, which a vertex cache
    // cannot), so neighbouring seeds are honoured only approximately.
    let (kept, depths): (Vec<Candidate>, Vec<u32>) = if config.max_depth >= MAX_DEPTH {
        (kept, depths)
    } else {
        let mut owner: HashMap<Lattice, usize> = HashMap::new();
        let mut out: (Vec<Candidate>, Vec<u32>) = (vec![], vec![]);
        for (c, d) in kept.into_iter().zip(depths) {
            let (o, _) = cell_box(c.p, d);
            if let Some(&other) = owner.get(&o) {
                let reason = format!("shares its voxel with {} at depth {d}", out.0[other].name);
                report.rejected.push(Rejection {
                    name: c.name.clone(),
                    reason,
                });
                continue;
            }
            owner.insert(o, out.0.len());
            out.0.push(c);
            out.1.push(d);
        }
        out
    };
    let boxes: Vec<LatticeBox> = kept
        .iter()
        .zip(&depths)
        .map(|(c, &d)| cell_box(c.p, d))
        .collect();
    // Supports overlap: a constraint's family reaches `influence` whatever its neighbours, and
    // where supports overlap the field shares the point among them (see `blend_families`).
    let radii: Vec<f64> = vec![config.influence; kept.len()];
    let placed: Vec<Placement> = kept
        .iter()
        .zip(boxes.iter().zip(&radii))
        .map(|(c, (&leaf, &radius))| Placement {
            rgb: c.p,
            leaf,
            radius,
        })
        .collect();
    let chosen: Vec<usize> = select(&placed)
        .into_iter()
        .enumerate()
        .filter_map(|(k, keep)| keep.then_some(k))
        .collect();

    // Representation (sufficient moments or samples) of the kept ones.
    let judges = judges();
    let total = chosen.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let represented: Vec<crate::represent::Represented> = chosen
        .par_iter()
        .map(|&k| {
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            if n.is_multiple_of(64) {
                progress(Stage::Constraints, n, total);
            }
            sufficient(
                &kept[k].measured,
                &judges,
                config.coefficient_threshold,
                config.coefficient_cap,
            )
        })
        .collect();
    progress(Stage::Constraints, total, total);
    let mut stored = Vec::with_capacity(total);
    for (&k, r) in chosen.iter().zip(represented) {
        let c = &kept[k];
        let count = r.representation.coefficient_count().unwrap_or(0);
        *report.coefficient_histogram.entry(count).or_default() += 1;
        if report
            .worst_representation
            .as_ref()
            .is_none_or(|w| r.worst_delta_e > w.1)
        {
            report.worst_representation = Some((
                c.name.clone(),
                r.worst_delta_e,
                r.worst_illuminant.to_string(),
            ));
        }
        stored.push(StoredConstraint {
            name: c.name.clone(),
            source: c.source.clone(),
            representation: r.representation,
            rgb: c.p.to_array(),
            depth: depths[k] as u8,
            radius: radii[k],
        });
    }
    report.constraints_kept = stored.len();
    stored
}

/// Indices sorted by red channel, for sweep-and-prune neighbour searches.
fn spatial_order(kept: &[Candidate]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..kept.len()).collect();
    order.sort_by(|&a, &b| kept[a].p.x.total_cmp(&kept[b].p.x));
    order
}

/// L∞ distance from each constraint's RGB to its nearest neighbour's (∞ when alone).
fn nearest_distances(kept: &[Candidate]) -> Vec<f64> {
    let order = spatial_order(kept);
    let mut nn = vec![f64::INFINITY; kept.len()];
    for (i, &a) in order.iter().enumerate() {
        for &b in &order[i + 1..] {
            let dx = kept[b].p.x - kept[a].p.x;
            if dx >= nn[a] {
                break;
            }
            let d = (kept[a].p - kept[b].p).abs().max_element();
            nn[a] = nn[a].min(d);
            nn[b] = nn[b].min(d);
        }
        for &b in order[..i].iter().rev() {
            let dx = kept[a].p.x - kept[b].p.x;
            if dx >= nn[a] {
                break;
            }
            let d = (kept[a].p - kept[b].p).abs().max_element();
            nn[a] = nn[a].min(d);
        }
    }
    nn
}

/// Whether the family is a valid reflectance on all 8 corners of the depth-`d` cell holding `p`.
fn corners_fit(fam: &Family, p: DVec3, depth: u32) -> bool {
    let (o, size) = cell_box(p, depth);
    (0..8u32).all(|c| {
        let v = corner(o, size, c);
        fam.fits_at(DVec3::from_array(v.map(|x| x as f64 / SCALE as f64)))
    })
}
