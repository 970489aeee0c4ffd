//! Combining several constraint sets: duplicate names skipped, identical spectra merged.

use crate::report::ReadReport;
use std::collections::{BTreeMap, HashMap};
use uplift_model::constraints::{same_spectrum, Constraint, IDENTICAL_TOLERANCE};
use uplift_spectral::spectrum::N_SAMPLES;

/// An `f64` ordered by [`f64::total_cmp`], to index spectra by their mean.
#[derive(Clone, Copy, Debug)]
struct Key(f64);

impl PartialEq for Key {
    fn eq(&self, other: &Self) -> bool {
        self.0.total_cmp(&other.0).is_eq()
    }
}
impl Eq for Key {}
impl PartialOrd for Key {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Key {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// Combines constraint sets in order. A later entry whose name is already taken is skipped
/// (`duplicate name, first from <source>`); a later entry whose spectrum equals an earlier one
/// (all 81 samples within [`IDENTICAL_TOLERANCE`]) is merged into it: skipped with
/// `identical spectrum to <name>; merged`, with a note in its report. Each report's `read` is
/// reduced accordingly, so the `read` counts add up to the number of constraints returned.
pub fn merge(sets: Vec<(Vec<Constraint>, ReadReport)>) -> (Vec<Constraint>, Vec<ReadReport>) {
    let mut out: Vec<Constraint> = Vec::new();
    let mut reports = Vec::with_capacity(sets.len());
    let mut names: HashMap<String, String> = HashMap::new();
    let mut by_mean: BTreeMap<Key, Vec<usize>> = BTreeMap::new();
    // Samples within the tolerance give means within it too (plus rounding).
    let window = 2.0 * IDENTICAL_TOLERANCE;
    for (constraints, mut report) in sets {
        for c in constraints {
            if let Some(first) = names.get(&c.name) {
                report.skip(c.name, format!("duplicate name, first from {first}"));
                report.read = report.read.saturating_sub(1);
                continue;
            }
            let mean = c.reflectance.iter().sum::<f64>() / N_SAMPLES as f64;
            let twin = if mean.is_finite() {
                by_mean
                    .range(Key(mean - window)..=Key(mean + window))
                    .flat_map(|(_, v)| v.iter())
                    .copied()
                    .find(|&j| {
                        out.get(j)
                            .is_some_and(|o| same_spectrum(&o.reflectance, &c.reflectance))
                    })
            } else {
                None
            };
            if let Some(earlier) = twin.and_then(|j| out.get(j)) {
                report.note(format!(
                    "merged {:?} into {:?} (from {}): identical spectra",
                    c.name, earlier.name, earlier.source
                ));
                report.skip(
                    c.name,
                    format!("identical spectrum to {}; merged", earlier.name),
                );
                report.read = report.read.saturating_sub(1);
                continue;
            }
            if mean.is_finite() {
                by_mean.entry(Key(mean)).or_default().push(out.len());
            }
            names.insert(c.name.clone(), c.source.clone());
            out.push(c);
        }
        reports.push(report);
    }
    (out, reports)
}
