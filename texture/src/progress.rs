//! Progress of a texture run, for a progress bar or a job's status: the stage ([`Stage`]), the
//! fraction of that stage done, the overall fraction and an estimate of the seconds left
//! ([`Update`]), delivered to a [`Progress`] sink.
//!
//! Any `Fn(&str, f64) + Sync` closure is a sink: it gets the stage's name and the overall
//! fraction, which is what `process_*` callers passed before [`Update`] existed.

use std::sync::Mutex;
use std::time::Instant;

/// A stage of the pipeline, in the order they run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Stage {
    /// Reading and decoding the input (for a streamed PNG: the first pass).
    Decode,
    /// Finding the distinct colours.
    Distinct,
    /// Uplifting each distinct colour.
    Uplift,
    /// Writing the outputs (for a streamed PNG this includes its second decoding pass).
    Encode,
}

impl Stage {
    /// The stage's name: `decode`, `distinct`, `uplift`, `encode`.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Decode => "decode",
            Stage::Distinct => "distinct",
            Stage::Uplift => "uplift",
            Stage::Encode => "encode",
        }
    }

    /// The part of the overall fraction this stage spans (encoding dominates).
    pub fn span(self) -> (f64, f64) {
        match self {
            Stage::Decode => (0.0, 0.1),
            Stage::Distinct => (0.1, 0.2),
            Stage::Uplift => (0.2, 0.5),
            Stage::Encode => (0.5, 1.0),
        }
    }
}

/// One progress report.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Update {
    /// The stage running.
    pub stage: Stage,
    /// Fraction of this stage done, 0..=1.
    pub stage_fraction: f64,
    /// Fraction of the whole run done, 0..=1, non-decreasing over a run.
    pub fraction: f64,
    /// Seconds left, extrapolated from the time taken so far (`None` until 1% is done).
    pub eta_s: Option<f64>,
}

/// Receives progress reports; called from worker threads, one call at a time.
pub trait Progress: Sync {
    /// One report.
    fn update(&self, u: Update);
}

impl<F: Fn(&str, f64) + Sync> Progress for F {
    fn update(&self, u: Update) {
        self(u.stage.name(), u.fraction)
    }
}

/// Wraps a sink: forwards only non-decreasing overall fractions, one call at a time, and fills in
/// the estimate of the time left.
pub(crate) struct Monotone<'a> {
    sink: &'a dyn Progress,
    start: Instant,
    last: Mutex<f64>,
}

impl<'a> Monotone<'a> {
    pub(crate) fn new(sink: &'a dyn Progress) -> Self {
        Monotone {
            sink,
            start: Instant::now(),
            last: Mutex::new(f64::NEG_INFINITY),
        }
    }

    /// Reports `stage_fraction` of `stage`.
    pub(crate) fn report(&self, stage: Stage, stage_fraction: f64) {
        let sf = stage_fraction.clamp(0.0, 1.0);
        let (a, b) = stage.span();
        let f = a + (b - a) * sf;
        if let Ok(mut last) = self.last.lock() {
            if f >= *last {
                *last = f;
                let t = self.start.elapsed().as_secs_f64();
                let eta_s = (f >= 0.01).then(|| t * (1.0 - f) / f);
                self.sink.update(Update {
                    stage,
                    stage_fraction: sf,
                    fraction: f,
                    eta_s,
                });
            }
        }
    }

    /// A `Fn(f64)` reporting fractions of `stage`.
    pub(crate) fn of(&self, stage: Stage) -> impl Fn(f64) + Sync + '_ {
        move |f| self.report(stage, f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closures_get_names_and_monotone_overall_fractions() {
        let seen = Mutex::new(vec![]);
        let sink = |s: &str, f: f64| seen.lock().unwrap().push((s.to_string(), f));
        let m = Monotone::new(&sink);
        m.report(Stage::Decode, 0.5);
        m.report(Stage::Uplift, 0.0);
        m.report(Stage::Distinct, 1.0); // 0.2: not below 0.2, forwarded
        m.report(Stage::Decode, 1.0); // 0.1: going back, dropped
        m.report(Stage::Encode, 1.0);
        let seen = seen.into_inner().unwrap();
        let f: Vec<f64> = seen.iter().map(|s| s.1).collect();
        assert_eq!(f, vec![0.05, 0.2, 0.2, 1.0]);
        assert_eq!(seen[3].0, "encode");
    }
}
