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

    /// Position in the run: 0 for decode … 3 for encode.
    pub fn index(self) -> usize {
        match self {
            Stage::Decode => 0,
            Stage::Distinct => 1,
            Stage::Uplift => 2,
            Stage::Encode => 3,
        }
    }

    /// The part of the overall fraction this stage spans before the run's work is estimated
    /// (afterwards the parts follow the estimated cost of each stage).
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
    /// Seconds left: the estimated cost still to go at the speed measured so far (before the work
    /// is estimated, extrapolated from the time so far, `None` until 1% is done).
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

/// What a run has to do, as far as it is known: what the stage costs are estimated from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Work {
    /// Texels.
    pub pixels: u64,
    /// Distinct colours, or `None` before the distinct pass (then guessed from the pixels).
    pub colours: Option<u64>,
    /// The decode stage decodes the whole image (otherwise a PNG is decoded row by row during
    /// the distinct and encode passes).
    pub decoded_whole: bool,
    /// PNG layers written (previews and heat map).
    pub layers: usize,
    /// The spectral EXR, if written.
    pub exr: Option<ExrWork>,
}

/// The spectral EXR's part of a run's work.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ExrWork {
    /// Bytes of samples per texel (channels × bytes per sample).
    pub texel_bytes: usize,
    /// Spectral bands per texel.
    pub bands: usize,
    /// Seconds per uncompressed byte of the compression (see [`compression_cost`]).
    pub s_per_byte: f64,
    /// Spectra are computed per strip (the table was over budget) rather than only copied.
    pub strip_spectra: bool,
}

/// Estimated cost of each stage, in nominal seconds on two cores of the machine the README's
/// figures come from (what matters is their ratios: the time left is rescaled by the measured
/// speed as the run goes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Costs(pub [f64; 4]);

/// Nominal seconds per texel of a PNG decoding pass.
const DECODE_S_PER_PX: f64 = 2.0e-8;
/// Per texel of the distinct-colour pass (besides decoding).
const DISTINCT_S_PER_PX: f64 = 1.0e-8;
/// Per distinct colour of the uplift, and per colour and PNG layer.
const UPLIFT_S_PER_COLOUR: f64 = 1.5e-7;
const UPLIFT_S_PER_LAYER: f64 = 0.5e-7;
/// Per texel and PNG layer written (indexing, filtering, deflate).
const PNG_S_PER_PX: f64 = 4.0e-8;
/// Per texel and band: spectra computed per strip (each strip's distinct colours, on noisy
/// textures three quarters of its texels) and copied, or copied from the image's table.
const STRIP_SPECTRUM_S_PER_BAND: f64 = 3.0e-9;
const COPY_S_PER_BAND: f64 = 4.0e-10;

/// Nominal seconds per uncompressed byte of the spectral EXR for a compression.
pub(crate) fn compression_cost(c: uplift_exr::ExrCompression) -> f64 {
    use uplift_exr::ExrCompression as C;
    match c {
        C::None => 1.0e-9,
        C::Rle => 3.0e-9,
        C::Zip | C::Zips => 2.0e-9,
        C::Piz => 7.0e-9,
    }
}

impl Costs {
    /// The stage costs of `work`.
    pub(crate) fn estimate(work: &Work) -> Costs {
        let px = work.pixels as f64;
        let colours = work.colours.unwrap_or(work.pixels / 4) as f64;
        let pass = if work.decoded_whole {
            0.0
        } else {
            DECODE_S_PER_PX * px
        };
        let decode = if work.decoded_whole {
            DECODE_S_PER_PX * px
        } else {
            0.0
        };
        let distinct = DISTINCT_S_PER_PX * px + pass;
        let uplift = colours * (UPLIFT_S_PER_COLOUR + UPLIFT_S_PER_LAYER * work.layers as f64);
        let exr = work.exr.map_or(0.0, |e| {
            let per_band = if e.strip_spectra {
                STRIP_SPECTRUM_S_PER_BAND
            } else {
                COPY_S_PER_BAND
            };
            px * (e.bands as f64 * per_band + e.texel_bytes as f64 * e.s_per_byte)
        });
        let encode = pass + exr + PNG_S_PER_PX * px * work.layers as f64;
        Costs([decode, distinct, uplift, encode])
    }

    /// The overall fraction done at `stage_fraction` of `stage`.
    fn fraction(&self, stage: Stage, stage_fraction: f64) -> f64 {
        let i = stage.index();
        let total: f64 = self.0.iter().sum();
        if total <= 0.0 {
            return 0.0;
        }
        (self.0[..i].iter().sum::<f64>() + self.0[i] * stage_fraction) / total
    }

    fn total(&self) -> f64 {
        self.0.iter().sum()
    }
}

/// Wraps a sink: forwards non-decreasing overall fractions, one call at a time, and fills in the
/// estimate of the time left.
///
/// Without [`Monotone::plan`] the stages span fixed parts of the whole ([`Stage::span`]) and the
/// time left is extrapolated from the time so far. Once the pipeline has planned the work, the
/// fraction is of the estimated cost ([`Costs`]) and the time left is the estimated cost still to
/// go times the measured speed, blended with the nominal speed early on so that the first
/// seconds of a run already give an honest figure.
pub(crate) struct Monotone<'a> {
    sink: &'a dyn Progress,
    start: Instant,
    state: Mutex<State>,
}

struct State {
    /// Last overall fraction forwarded.
    last: f64,
    /// Index of the last stage reported.
    stage: usize,
    costs: Option<Costs>,
}

/// Nominal seconds of work the measured speed is blended with, as a part of the total.
const PRIOR_PART: f64 = 0.05;

impl<'a> Monotone<'a> {
    pub(crate) fn new(sink: &'a dyn Progress) -> Self {
        Monotone {
            sink,
            start: Instant::now(),
            state: Mutex::new(State {
                last: f64::NEG_INFINITY,
                stage: 0,
                costs: None,
            }),
        }
    }

    /// Sets (or revises) the estimated work; later reports are fractions of it.
    pub(crate) fn plan(&self, work: &Work) {
        if let Ok(mut s) = self.state.lock() {
            s.costs = Some(Costs::estimate(work));
        }
    }

    /// Reports `stage_fraction` of `stage`.
    pub(crate) fn report(&self, stage: Stage, stage_fraction: f64) {
        let t = self.start.elapsed().as_secs_f64();
        self.report_at(stage, stage_fraction, t);
    }

    /// [`Monotone::report`] at `t` seconds into the run.
    fn report_at(&self, stage: Stage, stage_fraction: f64, t: f64) {
        let sf = if stage_fraction.is_nan() {
            0.0
        } else {
            stage_fraction.clamp(0.0, 1.0)
        };
        let Ok(mut s) = self.state.lock() else {
            return;
        };
        let (f, eta_s) = match s.costs {
            None => {
                let (a, b) = stage.span();
                let f = a + (b - a) * sf;
                if f < s.last {
                    return;
                }
                (f, (f >= 0.01).then(|| t * (1.0 - f) / f))
            }
            Some(costs) => {
                // A stage that went back is dropped; a revised plan never moves the fraction back.
                if stage.index() < s.stage {
                    return;
                }
                let f = costs.fraction(stage, sf);
                let total = costs.total();
                let done = f * total;
                let prior = PRIOR_PART * total;
                let speed = (t + prior) / (done + prior).max(f64::MIN_POSITIVE);
                (f.max(s.last), Some((total - done).max(0.0) * speed))
            }
        };
        s.last = f;
        s.stage = stage.index();
        self.sink.update(Update {
            stage,
            stage_fraction: sf,
            fraction: f,
            eta_s,
        });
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

    fn work(colours: Option<u64>) -> Work {
        Work {
            pixels: 1 << 24,
            colours,
            decoded_whole: false,
            layers: 3,
            exr: Some(ExrWork {
                texel_bytes: 168,
                bands: 81,
                s_per_byte: compression_cost(uplift_exr::ExrCompression::Zip),
                strip_spectra: true,
            }),
        }
    }

    /// Records every update.
    struct Log(Mutex<Vec<Update>>);

    impl Progress for Log {
        fn update(&self, u: Update) {
            self.0.lock().unwrap().push(u);
        }
    }

    #[test]
    fn planned_fractions_follow_the_stage_costs() {
        let w = work(Some(5_000_000));
        let c = Costs::estimate(&w);
        let total = c.total();
        // Encoding 4096² noisy texels to 81 bands dominates; no stage is free but decode
        // (streamed: its passes are the distinct and encode stages').
        assert_eq!(c.0[0], 0.0);
        assert!(c.0[1] > 0.0 && c.0[2] > 0.0 && c.0[3] > c.0[2]);
        let log = Log(Mutex::new(vec![]));
        let m = Monotone::new(&log);
        m.plan(&w);
        m.report_at(Stage::Uplift, 1.0, 1.0);
        m.report_at(Stage::Encode, 0.5, 2.0);
        let u = log.0.into_inner().unwrap();
        let done_uplift = (c.0[0] + c.0[1] + c.0[2]) / total;
        assert!((u[0].fraction - done_uplift).abs() < 1e-12);
        assert!((u[1].fraction - (done_uplift + 0.5 * c.0[3] / total)).abs() < 1e-12);
        // Against the fixed spans, uplift's end is not half of the run.
        assert!(done_uplift < 0.4, "{done_uplift}");
    }

    #[test]
    fn the_time_left_is_honest_from_the_start_and_follows_the_measured_speed() {
        let w = work(Some(5_000_000));
        let total = Costs::estimate(&w).total();
        let log = Log(Mutex::new(vec![]));
        let m = Monotone::new(&log);
        m.plan(&w);
        // At the start: the nominal estimate of the whole run, not "unknown".
        m.report_at(Stage::Distinct, 0.0, 0.0);
        // Half done at the nominal speed: half of it left.
        let half = |stage_f: f64| {
            let c = Costs::estimate(&w);
            c.fraction(Stage::Encode, stage_f)
        };
        let mut sf = 0.0;
        while half(sf) < 0.5 {
            sf += 1e-4;
        }
        m.report_at(Stage::Encode, sf, 0.5 * total);
        let u = log.0.into_inner().unwrap();
        let eta = |i: usize| u[i].eta_s.unwrap();
        assert!(
            (eta(0) - total).abs() < 1e-9 * total,
            "{} vs {total}",
            eta(0)
        );
        assert!((eta(1) - 0.5 * total).abs() < 1e-3 * total, "{}", eta(1));
        // A run going at a third of the nominal speed: the estimate follows it.
        let log = Log(Mutex::new(vec![]));
        let slow = Monotone::new(&log);
        slow.plan(&w);
        slow.report_at(Stage::Encode, sf, 1.5 * total);
        let u = log.0.into_inner().unwrap();
        // Half done in 3× the nominal time: about 3× the nominal half left (the prior pulls a
        // little towards the nominal speed).
        let e = u[0].eta_s.unwrap() / (0.5 * total);
        assert!(e > 2.6 && e < 3.0, "{e}");
    }

    #[test]
    fn a_revised_plan_never_moves_the_fraction_back() {
        let log = Log(Mutex::new(vec![]));
        let m = Monotone::new(&log);
        // Guessed colours (a quarter of the texels), then far fewer: the distinct stage's end
        // is a larger part of the revised whole, the uplift a smaller one.
        m.plan(&work(None));
        m.report_at(Stage::Distinct, 1.0, 0.5);
        m.plan(&work(Some(1_000)));
        m.report_at(Stage::Uplift, 0.0, 0.6);
        m.plan(&work(Some(16_000_000)));
        m.report_at(Stage::Uplift, 0.1, 0.7);
        m.report_at(Stage::Distinct, 1.0, 0.8); // going back: dropped
        m.report_at(Stage::Encode, 1.0, 9.0);
        let u = log.0.into_inner().unwrap();
        let f: Vec<f64> = u.iter().map(|u| u.fraction).collect();
        assert_eq!(f.len(), 4, "{f:?}");
        assert!(f.windows(2).all(|p| p[1] >= p[0]), "{f:?}");
        assert_eq!(u[2].stage, Stage::Uplift);
        assert_eq!(f[3], 1.0);
        assert_eq!(u[3].eta_s, Some(0.0));
    }
}
