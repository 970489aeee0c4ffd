//! The spectral grid every stored and returned spectrum uses: 380–780 nm at 5 nm (81 samples).
//!
//! Between samples a spectrum is the straight line joining them (the moment integration in
//! the model's moments assumes the same), so resampling to another grid is linear interpolation.

use serde::{Deserialize, Serialize};

/// First wavelength of the grid, in nm.
pub const LAMBDA_MIN: f64 = 380.0;
/// Last wavelength of the grid, in nm.
pub const LAMBDA_MAX: f64 = 780.0;
/// Spacing of the grid, in nm.
pub const LAMBDA_STEP: f64 = 5.0;
/// Number of samples on the grid.
pub const N_SAMPLES: usize = 81;

/// A reflectance (or any spectral quantity) sampled on the standard grid, in `f64` for arithmetic.
pub type Samples = [f64; N_SAMPLES];

/// Wavelength in nm of sample `i` of the standard grid.
#[inline]
pub fn wavelength(i: usize) -> f64 {
    LAMBDA_MIN + LAMBDA_STEP * i as f64
}

/// All wavelengths of the standard grid, in nm.
pub fn wavelengths() -> [f64; N_SAMPLES] {
    std::array::from_fn(wavelength)
}

/// A regular wavelength grid a caller asks for, e.g. `400:700:10`; must lie inside 380–780 nm.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WavelengthGrid {
    /// First wavelength, nm.
    pub start: f64,
    /// Last wavelength (inclusive when the step lands on it), nm.
    pub end: f64,
    /// Spacing, nm (> 0).
    pub step: f64,
}

/// Why a requested wavelength grid cannot be served.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GridError {
    #[error("wavelength grid must be written start:end:step (e.g. 380:780:5), got {0:?}")]
    Syntax(String),
    #[error(
        "wavelength grid {start}:{end}:{step} must satisfy 380 <= start <= end <= 780 and step >= 0.1 nm"
    )]
    Range { start: f64, end: f64, step: f64 },
    #[error("wavelength grid has {0} samples; at most {MAX_GRID_SAMPLES} are allowed")]
    TooMany(usize),
}

impl Default for WavelengthGrid {
    fn default() -> Self {
        WavelengthGrid {
            start: LAMBDA_MIN,
            end: LAMBDA_MAX,
            step: LAMBDA_STEP,
        }
    }
}

/// Smallest wavelength step of an output grid, nm.
pub const MIN_GRID_STEP: f64 = 0.1;
/// Most samples an output grid may have (380–780 nm at 0.1 nm).
pub const MAX_GRID_SAMPLES: usize = 4001;

impl WavelengthGrid {
    /// Checks the range (within 380–780 nm, step at least [`MIN_GRID_STEP`], at most
    /// [`MAX_GRID_SAMPLES`] samples) and builds the grid.
    pub fn new(start: f64, end: f64, step: f64) -> Result<Self, GridError> {
        let ok = start.is_finite() && end.is_finite() && step.is_finite();
        if !ok || start < LAMBDA_MIN || end > LAMBDA_MAX || start > end || step < MIN_GRID_STEP {
            return Err(GridError::Range { start, end, step });
        }
        // Counted in f64 first: a tiny step must not wrap the count.
        let count = ((end - start) / step + 1e-9).floor() + 1.0;
        if count > MAX_GRID_SAMPLES as f64 {
            return Err(GridError::TooMany(count.min(usize::MAX as f64) as usize));
        }
        Ok(WavelengthGrid { start, end, step })
    }

    /// Parses `start:end:step` and checks the range.
    pub fn parse(text: &str) -> Result<Self, GridError> {
        let [start, end, step] = Self::parse_numbers(text)?;
        Self::new(start, end, step)
    }

    /// Parses `start:end:step` into its three numbers, without checking the range: the one
    /// parser of the written form ([`WavelengthGrid::parse`] checks the range after it).
    pub fn parse_numbers(text: &str) -> Result<[f64; 3], GridError> {
        let syntax = || GridError::Syntax(text.to_string());
        let mut parts = text.split(':');
        let mut num = || -> Result<f64, GridError> {
            let part = parts.next().ok_or_else(syntax)?;
            part.trim().parse::<f64>().map_err(|_| syntax())
        };
        let numbers = [num()?, num()?, num()?];
        if parts.next().is_some() {
            return Err(syntax());
        }
        Ok(numbers)
    }

    /// Number of samples (the end is included when it falls on the grid, within 1e-9 nm).
    pub fn len(&self) -> usize {
        ((self.end - self.start) / self.step + 1e-9).floor() as usize + 1
    }

    /// Always false: a valid grid has at least one sample.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// True when this is the standard 380:780:5 grid (no resampling needed).
    pub fn is_standard(&self) -> bool {
        *self == WavelengthGrid::default()
    }

    /// The wavelengths of this grid, nm.
    pub fn wavelengths(&self) -> Vec<f64> {
        (0..self.len())
            .map(|i| self.start + self.step * i as f64)
            .collect()
    }

    /// Resamples a standard-grid spectrum onto this grid by linear interpolation, appending to `out`.
    pub fn resample_into(&self, spectrum: &[f32; N_SAMPLES], out: &mut Vec<f32>) {
        if self.is_standard() {
            out.extend_from_slice(spectrum);
            return;
        }
        out.extend(self.taps().map(|t| t.apply(spectrum)));
    }

    /// The interpolation tap of each of this grid's wavelengths.
    fn taps(&self) -> impl Iterator<Item = Tap> + '_ {
        (0..self.len()).map(|i| tap(self.start + self.step * i as f64))
    }
}

/// Where a wavelength falls between the standard samples: the lower sample `i` and the fraction
/// `t` towards sample `i + 1`. The value there is `s[i] (1 − t) + s[i + 1] t`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Tap {
    i: usize,
    t: f32,
}

/// The [`Tap`] of `lambda` (clamped to 380–780 nm).
fn tap(lambda: f64) -> Tap {
    let x = ((lambda - LAMBDA_MIN) / LAMBDA_STEP).clamp(0.0, (N_SAMPLES - 1) as f64);
    let i = (x.floor() as usize).min(N_SAMPLES - 2);
    Tap {
        i,
        t: (x - i as f64) as f32,
    }
}

impl Tap {
    #[inline(always)]
    fn apply(self, spectrum: &[f32; N_SAMPLES]) -> f32 {
        spectrum[self.i] * (1.0 - self.t) + spectrum[self.i + 1] * self.t
    }
}

/// Linear interpolation of a standard-grid spectrum at `lambda` (clamped to 380–780 nm).
pub fn sample_at(spectrum: &[f32; N_SAMPLES], lambda: f64) -> f32 {
    tap(lambda).apply(spectrum)
}

/// Linear interpolation of an `f64` standard-grid spectrum at `lambda` (clamped to 380–780 nm),
/// the position found in `f64` too: for unbounded spectra (emission) printed at full precision.
/// A NaN wavelength reads the first sample.
pub fn sample_at_f64(spectrum: &[f64; N_SAMPLES], lambda: f64) -> f64 {
    let x = ((lambda - LAMBDA_MIN) / LAMBDA_STEP).clamp(0.0, (N_SAMPLES - 1) as f64);
    let x = if x.is_nan() { 0.0 } else { x };
    let i = (x.floor() as usize).min(N_SAMPLES - 2);
    let t = x - i as f64;
    spectrum[i] * (1.0 - t) + spectrum[i + 1] * t
}

/// [`WavelengthGrid::resample_into`] with the grid's taps computed once, for resampling many
/// spectra onto one grid (the same values, without the per-sample division and `floor`).
#[derive(Clone, Debug)]
pub struct Resampler {
    /// One tap per output sample; empty for the standard grid (a copy).
    taps: Vec<Tap>,
}

impl Resampler {
    /// The taps of `grid`.
    pub fn new(grid: &WavelengthGrid) -> Resampler {
        let taps = if grid.is_standard() {
            vec![]
        } else {
            grid.taps().collect()
        };
        Resampler { taps }
    }

    /// Number of output samples.
    pub fn len(&self) -> usize {
        if self.is_standard() {
            N_SAMPLES
        } else {
            self.taps.len()
        }
    }

    /// Always false: a grid has at least one sample.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// True for the standard grid (resampling copies).
    pub fn is_standard(&self) -> bool {
        self.taps.is_empty()
    }

    /// `spectrum` resampled into `out` (up to the shorter of `out` and [`Resampler::len`]).
    #[inline]
    pub fn resample(&self, spectrum: &[f32; N_SAMPLES], out: &mut [f32]) {
        if self.is_standard() {
            let n = out.len().min(N_SAMPLES);
            out[..n].copy_from_slice(&spectrum[..n]);
            return;
        }
        for (o, tap) in out.iter_mut().zip(&self.taps) {
            *o = tap.apply(spectrum);
        }
    }
}

/// Resamples arbitrary `(wavelength, value)` data onto the standard grid by linear interpolation.
///
/// Returns `None` when the data does not cover 380–780 nm (within half a step) or is not increasing.
pub fn resample_to_standard(lambdas: &[f64], values: &[f64]) -> Option<Samples> {
    if lambdas.len() != values.len() || lambdas.len() < 2 {
        return None;
    }
    if lambdas.windows(2).any(|w| w[1] <= w[0]) {
        return None;
    }
    let tol = LAMBDA_STEP / 2.0;
    if lambdas[0] > LAMBDA_MIN + tol || *lambdas.last()? < LAMBDA_MAX - tol {
        return None;
    }
    let mut out = [0.0; N_SAMPLES];
    let mut j = 0;
    for (i, o) in out.iter_mut().enumerate() {
        let l = wavelength(i);
        if l <= lambdas[0] {
            *o = values[0];
            continue;
        }
        if l >= *lambdas.last()? {
            *o = *values.last()?;
            continue;
        }
        while lambdas[j + 1] < l {
            j += 1;
        }
        let t = (l - lambdas[j]) / (lambdas[j + 1] - lambdas[j]);
        *o = values[j] * (1.0 - t) + values[j + 1] * t;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resampler_gives_resample_into_values() {
        let spectrum: [f32; N_SAMPLES] =
            std::array::from_fn(|i| (i as f32 * 0.37).sin() * 0.4 + 0.5);
        for (start, end, step) in [
            (400.0, 700.0, 10.0),
            (380.0, 780.0, 5.0),
            (381.3, 779.0, 2.7),
            (550.0, 550.0, 1.0),
            (380.0, 780.0, 0.1),
        ] {
            let grid = WavelengthGrid::new(start, end, step).unwrap();
            let mut want = vec![];
            grid.resample_into(&spectrum, &mut want);
            let r = Resampler::new(&grid);
            assert_eq!(r.len(), want.len());
            assert_eq!(r.is_standard(), grid.is_standard());
            let mut got = vec![f32::NAN; r.len()];
            r.resample(&spectrum, &mut got);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want), "{start}:{end}:{step}");
        }
    }

    #[test]
    fn f64_samples_interpolate_between_grid_points() {
        let s: [f64; N_SAMPLES] = std::array::from_fn(|i| 1e6 * i as f64);
        assert_eq!(sample_at_f64(&s, 385.0), 1e6);
        assert_eq!(sample_at_f64(&s, 387.5), 1.5e6);
        assert_eq!(sample_at_f64(&s, 900.0), 80e6);
        assert_eq!(sample_at_f64(&s, f64::NAN), 0.0);
    }

    #[test]
    fn standard_grid_has_81_samples() {
        assert_eq!(WavelengthGrid::default().len(), 81);
        assert_eq!(wavelengths()[80], 780.0);
    }

    #[test]
    fn parse_rejects_bad_grids() {
        assert!(WavelengthGrid::parse("380:780").is_err());
        assert!(WavelengthGrid::parse("300:780:5").is_err());
        assert!(WavelengthGrid::parse("400:700:0").is_err());
        assert!(WavelengthGrid::parse("700:400:5").is_err());
        assert!(WavelengthGrid::parse("a:b:c").is_err());
        assert!(WavelengthGrid::parse("400:700:10:5").is_err());
        assert_eq!(
            WavelengthGrid::parse_numbers(" 300 :900:0"),
            Ok([300.0, 900.0, 0.0])
        );
        assert_eq!(WavelengthGrid::parse("400:700:10").unwrap().len(), 31);
    }

    #[test]
    fn tiny_steps_are_refused_not_wrapped_to_an_empty_grid() {
        // A step of 1e-20 once wrapped the sample count to 0 and answered empty spectra.
        for step in [1e-20, 1e-300, 0.05, f64::MIN_POSITIVE] {
            assert!(
                matches!(
                    WavelengthGrid::new(380.0, 780.0, step),
                    Err(GridError::Range { .. })
                ),
                "{step}"
            );
        }
        let finest = WavelengthGrid::new(380.0, 780.0, MIN_GRID_STEP).unwrap();
        assert_eq!(finest.len(), MAX_GRID_SAMPLES);
        assert_eq!(WavelengthGrid::new(500.0, 500.0, 0.1).unwrap().len(), 1);
    }

    #[test]
    fn resampling_hits_samples_and_midpoints() {
        let s: [f32; N_SAMPLES] = std::array::from_fn(|i| i as f32);
        let g = WavelengthGrid::parse("382.5:392.5:5").unwrap();
        let mut out = vec![];
        g.resample_into(&s, &mut out);
        assert_eq!(out, vec![0.5, 1.5, 2.5]);
    }

    #[test]
    fn resample_to_standard_from_10nm() {
        let l: Vec<f64> = (0..41).map(|i| 380.0 + 10.0 * i as f64).collect();
        let v: Vec<f64> = l.iter().map(|x| x / 1000.0).collect();
        let s = resample_to_standard(&l, &v).unwrap();
        assert!((s[1] - 0.385).abs() < 1e-12);
        assert!(resample_to_standard(&l[..20], &v[..20]).is_none());
    }
}
