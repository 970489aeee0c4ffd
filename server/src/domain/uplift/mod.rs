//! The uplift query as a domain operation: [`input`] reads and checks it into an
//! [`UpliftBatch`], [`output`] computes the answer's bytes, and [`answer`] decides, in one
//! place, whether that happens inline on the async thread (small queries, tens of µs) or on the
//! compute pool (large ones).
//!
//! - [`input`]: JSON bodies and query strings → [`UpliftBatch`], every value checked once.
//! - [`output`]: [`output::compute`] → [`Output`], JSON text or little-endian `f32` rows.

pub mod input;
pub mod output;
mod query;

use crate::domain::compute::Compute;
use crate::domain::models::ServedModel;
use bytes::Bytes;
use std::sync::Arc;
use uplift_spectral::spectrum::N_SAMPLES;

pub use input::{parse_body, parse_colour, parse_query};
pub use output::{grid_header, Output};
pub use query::{Format, UpliftBatch, UpliftError, UpliftLimits};

/// Output samples up to which a query is answered inline on the async thread (tens of µs).
pub const INLINE_SAMPLES: usize = 64 * N_SAMPLES;
/// Body bytes up to which a JSON body is parsed inline.
pub const INLINE_BODY_BYTES: usize = 8 * 1024;
/// A query as it arrives: a JSON body still to parse, or already checked.
pub enum Input {
    /// A `POST` body, parsed against these limits.
    Body(Bytes, UpliftLimits),
    /// A checked batch (e.g. from a query string).
    Checked(UpliftBatch),
}

impl Input {
    fn into_batch(self) -> Result<UpliftBatch, UpliftError> {
        match self {
            Input::Body(body, limits) => parse_body(&body, &limits),
            Input::Checked(batch) => Ok(batch),
        }
    }
}

/// Answers a query with `served`: small bodies are parsed and small batches computed inline,
/// everything else (parsing included) runs on the compute pool, in parallel chunks.
pub async fn answer(
    compute: &Compute,
    served: Arc<ServedModel>,
    input: Input,
    format: Format,
) -> Result<(UpliftBatch, Output), UpliftError> {
    let input = match input {
        Input::Body(body, limits) if body.len() <= INLINE_BODY_BYTES => {
            Input::Checked(parse_body(&body, &limits)?)
        }
        other => other,
    };
    if let Input::Checked(batch) = &input {
        if batch.samples() <= INLINE_SAMPLES {
            let out = output::compute(&served, batch, format, false, None)?;
            return input.into_batch().map(|b| (b, out));
        }
    }
    compute
        .run(move |cancel| {
            let batch = input.into_batch()?;
            let out = output::compute(&served, &batch, format, true, Some(cancel))?;
            Ok((batch, out))
        })
        .await
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::compute::Cancel;
    use crate::domain::models::{make_served, ServedModel};
    use uplift_api::RgbForm;
    use uplift_api::{UpliftQuery, UpliftResponse};
    use uplift_model::{FitConfig, Model};
    use uplift_spectral::spectrum::WavelengthGrid;

    fn limits(max_colours: usize) -> UpliftLimits {
        UpliftLimits { max_colours }
    }

    fn served() -> ServedModel {
        let model = Model::fit(
            &FitConfig {
                base_depth: 2,
                ..Default::default()
            },
            &[],
            &|_, _, _| {},
        )
        .expect("fit");
        make_served("t\"q".into(), model, true, None)
    }

    fn detail(r: Result<UpliftBatch, UpliftError>) -> (Rejected, String) {
        let e = r.expect_err("an error");
        (Rejected::of(&e), e.to_string())
    }

    /// The error's variant, for comparisons.
    #[derive(Debug, PartialEq)]
    enum Rejected {
        Malformed,
        Invalid,
        TooMany,
        Outside,
        Other,
    }

    impl Rejected {
        fn of(e: &UpliftError) -> Rejected {
            match e {
                UpliftError::MalformedJson(_) => Rejected::Malformed,
                UpliftError::Invalid(_) => Rejected::Invalid,
                UpliftError::TooManyColours(_) => Rejected::TooMany,
                UpliftError::Outside(_) => Rejected::Outside,
                _ => Rejected::Other,
            }
        }
    }

    #[test]
    fn scene_models_say_what_they_model() {
        use uplift_model::model::{OutsidePolicy, Scene};
        let colours = [[0.2, 0.2, 0.2], [0.21, 0.19, 0.2]];
        let l = limits(10);
        let body = br#"{"rgb": [[0.2,0.2,0.2],[0.9,0.1,0.8]], "encoding": "linear"}"#;
        for outside in [OutsidePolicy::Sigmoid, OutsidePolicy::Error] {
            let scene = Scene {
                colours: &colours,
                texels8: &[],
                keep_all_constraints: false,
                outside,
            };
            let config = FitConfig {
                base_depth: 3,
                ..Default::default()
            };
            let model = Model::fit_scene(&config, &[], &scene, &|_, _, _| {}).expect("fit");
            let served = make_served("scene".into(), model, false, None);
            let job = parse_body(body, &l).expect("valid");
            match (
                outside,
                output::compute(&served, &job, Format::Json, false, None),
            ) {
                (OutsidePolicy::Sigmoid, Ok(out)) => {
                    let text: Vec<u8> = out.chunks.iter().flat_map(|c| c.to_vec()).collect();
                    let v: UpliftResponse = serde_json::from_slice(&text).expect("json");
                    assert_eq!(v.modelled, vec![true, false]);
                    assert_eq!(out.unmodelled, 1);
                }
                (OutsidePolicy::Error, Err(e)) => {
                    assert_eq!(Rejected::of(&e), Rejected::Outside);
                    assert!(
                        e.to_string().starts_with("rgb[1] lies outside the region"),
                        "{e}"
                    );
                }
                (policy, other) => panic!("{policy:?}: unexpected {:?}", other.map(|o| o.rows)),
            }
        }
    }

    #[test]
    fn body_errors_name_the_element() {
        let l = limits(10);
        let (k, d) = detail(parse_body(br#"{"rgb": [[0,0,0],[0.5,1.5,0]]}"#, &l));
        assert_eq!(
            (k, d.as_str()),
            (Rejected::Invalid, "rgb[1][1] = 1.5 lies outside [0, 1]")
        );
        let (k, d) = detail(parse_body(br#"{"rgb": [[0,0]]}"#, &l));
        assert_eq!(k, Rejected::Invalid);
        assert!(d.starts_with("rgb[0] has 2 values; expected 3"), "{d}");
        let (k, _) = detail(parse_body(br#"{"rgb": [[0,0,0]"#, &l));
        assert_eq!(k, Rejected::Malformed);
        let (k, d) = detail(parse_body(
            br#"{"rgb": [[1,2,3.5]], "encoding": "srgb8"}"#,
            &l,
        ));
        assert_eq!(
            (k, d.as_str()),
            (
                Rejected::Invalid,
                "rgb[0][2] = 3.5 is not an integer in 0..=255 (encoding srgb8)"
            )
        );
        let many = format!("{{\"rgb\": [{}]}}", ["[0,0,0]"; 11].join(","));
        assert_eq!(detail(parse_body(many.as_bytes(), &l)).0, Rejected::TooMany);
        let job = parse_body(br#"{"rgb": [[0,128,255]], "encoding": "srgb8", "wavelengths": {"start": 400, "end": 700, "step": 10}}"#, &l)
            .expect("valid");
        assert_eq!(
            (job.rgb[0], job.encoding, job.grid.len()),
            ([0.0, 128.0, 255.0], RgbForm::Srgb8, 31)
        );
    }

    #[test]
    fn query_errors_name_the_channel() {
        let l = limits(10);
        let q = |rgb: &str| UpliftQuery {
            rgb: rgb.into(),
            encoding: None,
            wavelengths: None,
        };
        assert_eq!(
            detail(parse_query(q("0.1,inf,0"), &l)).1,
            "rgb[1] = inf is not a finite number"
        );
        assert!(parse_query(q("0.1,0.2,-0"), &l).is_ok(), "-0 is 0");
        assert!(parse_query(q(" 0.1, 0.2 ,0.3"), &l).is_ok());
        assert_eq!(detail(parse_query(q("1,2,3,4"), &l)).0, Rejected::Invalid);
    }

    #[test]
    fn parallel_json_and_binary_agree_with_serial() {
        let s = served();
        let rgb: Vec<[f64; 3]> = (0..5000)
            .map(|i| {
                [
                    (i % 13) as f64 / 12.0,
                    (i % 7) as f64 / 6.0,
                    (i % 5) as f64 / 4.0,
                ]
            })
            .collect();
        let job = UpliftBatch {
            rgb,
            encoding: RgbForm::SRGB,
            grid: WavelengthGrid::default(),
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .expect("pool");
        let par = pool
            .install(|| output::compute(&s, &job, Format::Json, true, None))
            .expect("json")
            .to_vec();
        let ser = output::compute(&s, &job, Format::Json, false, None)
            .expect("json")
            .to_vec();
        assert_eq!(par, ser);
        // The hand-written JSON has exactly the documented shape.
        let r: UpliftResponse = serde_json::from_slice(&par).expect("documented shape");
        assert_eq!(
            (
                r.model.as_str(),
                r.spectra.len(),
                r.constraints.len(),
                r.wavelengths.len()
            ),
            ("t\"q", 5000, 5000, 81)
        );
        let bin = pool
            .install(|| output::compute(&s, &job, Format::Binary, true, None))
            .expect("binary");
        assert_eq!(
            (bin.rows, bin.samples, bin.len()),
            (5000, 81, 5000 * 81 * 4)
        );
        let floats: Vec<f32> = bin
            .to_vec()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        for i in [0, 511, 512, 4999] {
            assert_eq!(&floats[i * 81..(i + 1) * 81], &r.spectra[i][..], "row {i}");
        }
        // A resampled grid.
        let job = UpliftBatch {
            grid: WavelengthGrid::new(400.0, 700.0, 2.5).expect("grid"),
            ..job
        };
        let bin = output::compute(&s, &job, Format::Binary, false, None).expect("binary");
        assert_eq!(bin.len(), 5000 * 121 * 4);
        let r: UpliftResponse = serde_json::from_slice(
            &output::compute(&s, &job, Format::Json, false, None)
                .expect("json")
                .to_vec(),
        )
        .expect("shape");
        assert_eq!(r.wavelengths.len(), 121);
        assert_eq!(r.wavelengths[1], 402.5);
    }

    #[test]
    fn a_cancelled_batch_stops() {
        let s = served();
        let job = UpliftBatch {
            rgb: vec![[0.5; 3]; 10_000],
            encoding: RgbForm::LINEAR,
            grid: WavelengthGrid::default(),
        };
        let cancel = Cancel::default();
        cancel.cancel();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .expect("pool");
        let r = pool.install(|| output::compute(&s, &job, Format::Binary, true, Some(&cancel)));
        assert!(matches!(r, Err(UpliftError::Abandoned)));
    }
}
