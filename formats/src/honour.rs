//! After a fit, per constraint source: how many of its entries the model kept, merged and
//! rejected (and why), which were extended, and how closely the model gives back the kept ones:
//! the worst ΔE76 under FL11 between the model's answer at an entry's RGB and its measured
//! spectrum. So a user sees at once that their scans hold.

use crate::report::ReadReport;
use std::collections::HashMap;
use uplift_model::constraints::Constraint;
use uplift_model::model::{Model, Rejection, SourceFit};
use uplift_spectral::colour::{delta_e76, Colorimeter, Illuminant};
use uplift_spectral::spectrum::N_SAMPLES;

/// The reason [`merge`](crate::merge()) gives an entry it folded into an identical earlier one.
fn is_merge(reason: &str) -> bool {
    reason.ends_with("; merged")
}

/// One [`SourceFit`] per report, in order. `given` are the constraints the model was fitted to
/// (after [`merge`](crate::merge())), `reports` their readers' reports.
pub fn source_fits(model: &Model, given: &[Constraint], reports: &[ReadReport]) -> Vec<SourceFit> {
    let source_of: HashMap<&str, &str> = given
        .iter()
        .map(|c| (c.name.as_str(), c.source.as_str()))
        .collect();
    let measured: HashMap<&str, &Constraint> = given.iter().map(|c| (c.name.as_str(), c)).collect();
    let from = |name: &str, source: &str| source_of.get(name).is_some_and(|s| *s == source);
    let fl11 = Illuminant::by_name("FL11")
        .ok()
        .map(|i| Colorimeter::new(&i));
    let fit = model.data().report.clone();
    let mut answer = [0f32; N_SAMPLES];
    reports
        .iter()
        .map(|r| {
            let src = r.source.as_str();
            let reader_merged = r.skipped.iter().filter(|s| is_merge(&s.reason)).count();
            let mut rejected: Vec<Rejection> = fit
                .rejected
                .iter()
                .filter(|j| from(&j.name, src))
                .cloned()
                .collect();
            rejected.extend(
                fit.metamers
                    .iter()
                    .filter(|m| from(&m.dropped, src))
                    .map(|m| Rejection {
                        name: m.dropped.clone(),
                        reason: format!("true metamer of {} (kept)", m.kept),
                    }),
            );
            let mut kept = 0;
            let mut worst: Option<(String, f64)> = None;
            for c in model.constraints() {
                if c.source != src {
                    continue;
                }
                kept += 1;
                let (Some(fl11), Some(m)) = (&fl11, measured.get(c.name.as_str())) else {
                    continue;
                };
                model.uplift(c.rgb, &mut answer);
                let de = delta_e76(fl11.lab(&m.reflectance), fl11.lab_f32(&answer));
                if !worst.as_ref().is_some_and(|(_, w)| *w >= de) {
                    worst = Some((c.name.clone(), de));
                }
            }
            SourceFit {
                source: r.source.clone(),
                entries: r.read + r.skipped.len(),
                skipped: r.skipped.len() - reader_merged,
                extended: r.extended.map_or(0, |e| e.entries),
                measured_nm: r.extended.map(|e| [e.first_nm, e.last_nm]),
                kept,
                merged: reader_merged + fit.merged.iter().filter(|(m, _)| from(m, src)).count(),
                rejected,
                worst_fl11: worst,
            }
        })
        .collect()
}
