//! Onto the model's grid: every reader's spectra, at their own wavelengths, become samples on
//! 380–780 nm at 5 nm here (one implementation for all readers). Inside the measured range the
//! samples are interpolated linearly; a range short of 380 or 780 nm is extended as
//! CIE 015:2018 recommends, by repeating the nearest measured value, when [`Extrapolate::Nearest`]
//! is asked and the data covers at least [`EXTEND_FROM`]–[`EXTEND_TO`] nm.

use crate::report::ConstraintError;
use uplift_spectral::spectrum::{
    resample_to_standard, Samples, LAMBDA_MAX, LAMBDA_MIN, LAMBDA_STEP,
};

/// The least measured range extended to 380–780 nm: the CIE 1931 observer's colour-matching
/// functions carry almost all their weight inside it, so the repeated ends change little.
pub const EXTEND_FROM: f64 = 400.0;
/// See [`EXTEND_FROM`].
pub const EXTEND_TO: f64 = 700.0;

/// What to do with a spectrum that does not reach 380 or 780 nm.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Extrapolate {
    /// Repeat the nearest measured value out to 380 and 780 nm (CIE 015:2018), for data covering
    /// at least [`EXTEND_FROM`]–[`EXTEND_TO`] nm; noted in the report.
    #[default]
    Nearest,
    /// Refuse data not covering 380–780 nm.
    None,
}

impl Extrapolate {
    /// The names [`Extrapolate::parse`] takes, for messages.
    pub const NAMES: &'static str = "nearest (CIE 015: repeat the nearest measured value) or none";

    /// `nearest` (or `cie`) and `none`.
    pub fn parse(name: &str) -> Option<Extrapolate> {
        match name.trim().to_ascii_lowercase().as_str() {
            "nearest" | "cie" => Some(Extrapolate::Nearest),
            "none" => Some(Extrapolate::None),
            _ => None,
        }
    }

    /// The range data must cover to be read: 380–780 nm, or 400–700 nm when extended.
    fn needed(self) -> (f64, f64) {
        match self {
            Extrapolate::Nearest => (EXTEND_FROM, EXTEND_TO),
            Extrapolate::None => (LAMBDA_MIN, LAMBDA_MAX),
        }
    }
}

/// Wavelengths within half a model step of a bound count as reaching it (as
/// [`resample_to_standard`] holds the end value over that half step).
const REACH: f64 = LAMBDA_STEP / 2.0;

/// True when `first`–`last` nm reaches `lo`–`hi` nm.
fn covers(first: f64, last: f64, (lo, hi): (f64, f64)) -> bool {
    first <= lo + REACH && last >= hi - REACH
}

/// A whole file's grid `first`–`last` nm: an error when `extrapolate` cannot use it.
pub(crate) fn check_grid(
    first: f64,
    last: f64,
    extrapolate: Extrapolate,
    file: &str,
) -> Result<(), ConstraintError> {
    if covers(first, last, extrapolate.needed()) {
        return Ok(());
    }
    Err(match extrapolate {
        Extrapolate::None => ConstraintError::GridRange {
            file: file.to_string(),
            first,
            last,
        },
        Extrapolate::Nearest => ConstraintError::ShortGrid {
            file: file.to_string(),
            first,
            last,
        },
    })
}

/// One spectrum on the model's grid, and whether its ends were extended; `None` when its
/// wavelengths do not increase, disagree in count with its values, or do not cover what
/// `extrapolate` needs.
///
/// Inside the data: `s(λ) = v_j + (λ − λ_j)(v_{j+1} − v_j)/(λ_{j+1} − λ_j)` for
/// `λ_j ≤ λ ≤ λ_{j+1}`; outside it (extended): `s(λ) = v_0` below `λ_0`, `v_last` above `λ_last`.
pub(crate) fn to_standard(
    lambdas: &[f64],
    values: &[f64],
    extrapolate: Extrapolate,
) -> Option<(Samples, bool)> {
    if let Some(s) = resample_to_standard(lambdas, values) {
        return Some((s, false));
    }
    let (&first, &last) = (lambdas.first()?, lambdas.last()?);
    if extrapolate == Extrapolate::None || !covers(first, last, extrapolate.needed()) {
        return None;
    }
    let (&v_first, &v_last) = (values.first()?, values.last()?);
    // Anchors at 380 and 780 nm carrying the end values make the linear interpolation repeat
    // them over the gap.
    let (mut l, mut v) = (Vec::with_capacity(lambdas.len() + 2), Vec::new());
    if first > LAMBDA_MIN {
        l.push(LAMBDA_MIN);
        v.push(v_first);
    }
    l.extend_from_slice(lambdas);
    v.extend_from_slice(values);
    if last < LAMBDA_MAX {
        l.push(LAMBDA_MAX);
        v.push(v_last);
    }
    resample_to_standard(&l, &v).map(|s| (s, true))
}

#[cfg(test)]
mod tests {
    use super::*;
    use uplift_spectral::spectrum::wavelength;

    fn grid(start: f64, step: f64, end: f64) -> Vec<f64> {
        let n = ((end - start) / step).round() as usize + 1;
        (0..n).map(|i| start + step * i as f64).collect()
    }

    #[test]
    fn short_ranges_repeat_the_nearest_value_and_keep_the_inside() {
        let l = grid(400.0, 10.0, 700.0);
        let v: Vec<f64> = l.iter().map(|x| (x - 350.0) / 500.0).collect();
        let (s, extended) = to_standard(&l, &v, Extrapolate::Nearest).unwrap();
        assert!(extended);
        for (i, x) in s.iter().enumerate() {
            let lambda = wavelength(i);
            let want = (lambda.clamp(400.0, 700.0) - 350.0) / 500.0;
            assert!((x - want).abs() < 1e-12, "{lambda} nm: {x} vs {want}");
        }
        assert_eq!(to_standard(&l, &v, Extrapolate::None), None);
    }

    #[test]
    fn full_ranges_are_untouched_by_the_policy() {
        let l = grid(380.0, 10.0, 780.0);
        let v: Vec<f64> = l.iter().map(|x| (x / 37.0).sin() * 0.4 + 0.5).collect();
        let plain = resample_to_standard(&l, &v).unwrap();
        for policy in [Extrapolate::Nearest, Extrapolate::None] {
            assert_eq!(to_standard(&l, &v, policy), Some((plain, false)));
        }
    }

    #[test]
    fn ranges_short_of_400_700_are_refused_even_when_extending() {
        let l = grid(420.0, 10.0, 700.0);
        let v = vec![0.5; l.len()];
        assert_eq!(to_standard(&l, &v, Extrapolate::Nearest), None);
        assert!(check_grid(420.0, 700.0, Extrapolate::Nearest, "f").is_err());
        assert!(check_grid(400.0, 700.0, Extrapolate::Nearest, "f").is_ok());
        let e = check_grid(400.0, 700.0, Extrapolate::None, "f").unwrap_err();
        assert_eq!(
            e.to_string(),
            "f: the wavelength grid 400-700 nm does not cover 380-780 nm"
        );
    }

    #[test]
    fn policies_parse_by_name() {
        assert_eq!(Extrapolate::parse("CIE"), Some(Extrapolate::Nearest));
        assert_eq!(Extrapolate::parse("none"), Some(Extrapolate::None));
        assert_eq!(Extrapolate::parse("linear"), None);
    }
}
