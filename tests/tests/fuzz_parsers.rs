//! Property-based fuzzing of the parsers that take outside bytes: the CSV, ART, CxF and CGATS
//! (i1Profiler, ArgyllCMS `.ti3`/`.sp`) constraint readers, the model file loader (bit flips and truncations, with the checksum
//! recomputed so the damage reaches the section decoder), and `start:end:step` grids. The
//! property for each: no panic, and a clear error or a valid answer.
//!
//! CI runs a short budget (`PROPTEST_CASES`, default 256 per target here). The long run of every
//! fuzz target (this file's, `fuzz_service/`'s and `fuzz_images.rs`'s; figures in the README):
//! `PROPTEST_CASES=1000000 cargo test -p uplift-tests --test fuzz_parsers --test fuzz_service
//! --test fuzz_images -- --nocapture`.

use proptest::prelude::*;
use std::sync::OnceLock;
use uplift_model::model::{FitConfig, Model};
use uplift_spectral::spectrum::WavelengthGrid;

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256)
}

/// A small valid model file (TCS constraints, base depth 2), made once.
fn model_bytes() -> &'static [u8] {
    static B: OnceLock<Vec<u8>> = OnceLock::new();
    B.get_or_init(|| {
        let (chips, _) = uplift_formats::builtin("tcs").expect("tcs");
        let config = FitConfig {
            base_depth: 2,
            ..Default::default()
        };
        let m = Model::fit(&config, &chips[..4], &|_, _, _| {}).expect("fit");
        m.to_bytes().expect("bytes")
    })
}

/// Re-frames a payload with a valid length and checksum, so the decoder itself is exercised.
fn reframe(original: &[u8], payload: &[u8]) -> Vec<u8> {
    let mut out = original[..12].to_vec();
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
    out.extend_from_slice(payload);
    out
}

/// Text made of pieces the readers look for, so random inputs get past the first check.
fn reader_text() -> impl Strategy<Value = String> {
    let piece = prop_oneof![
        Just("name,380,385,390\n".to_string()),
        Just("name;380;780\n".to_string()),
        Just("a,0.5,0.5,0.5\n".to_string()),
        Just("Entry ID : x\n".to_string()),
        Just("Maximum sample value : 100\n{\n".to_string()),
        Just("}\n".to_string()),
        Just("<cc:Object Name=\"a\"><cc:ReflectanceSpectrum StartWL=\"380\">".to_string()),
        Just("0.1 0.2 0.3</cc:ReflectanceSpectrum></cc:Object>".to_string()),
        Just("# comment\n".to_string()),
        Just("BEGIN_DATA_FORMAT\nSPEC_400 SPEC_700\nEND_DATA_FORMAT\nBEGIN_DATA\n".to_string()),
        Just("END_DATA\n".to_string()),
        "[0-9.,;:eE+\\- \n\t\"<>/=a-z]{0,24}",
        any::<String>(),
    ];
    prop::collection::vec(piece, 0..24).prop_map(|v| v.concat())
}

/// CGATS.17 text made of its keywords, spectral field names and values in any order, so random
/// inputs reach the table checks, the spectral fields and the range extension.
fn cgats_text() -> impl Strategy<Value = String> {
    let piece = prop_oneof![
        Just("CGATS.17\n".to_string()),
        Just("CTI3\n".to_string()),
        Just("NUMBER_OF_FIELDS 3\n".to_string()),
        Just("NUMBER_OF_SETS 1\n".to_string()),
        Just("BEGIN_DATA_FORMAT\n".to_string()),
        Just("SAMPLE_NAME SPECTRAL_NM_400 SPEC_700\n".to_string()),
        Just("nm380 nm550 nm780 ".to_string()),
        Just("END_DATA_FORMAT\n".to_string()),
        Just("BEGIN_DATA\n".to_string()),
        Just("\"a b\" 0.5 50\n".to_string()),
        Just("END_DATA\n".to_string()),
        Just("SPECTRAL_START_NM 380\nSPECTRAL_END_NM 780\nSPECTRAL_BANDS 2\n".to_string()),
        Just("SPECTRAL_NORM \"100\"\n".to_string()),
        "[0-9.eE+\\- \n\"#_A-Za-z]{0,24}",
        any::<String>(),
    ];
    prop::collection::vec(piece, 0..32).prop_map(|v| v.concat())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    #[test]
    fn cgats_reader_never_panics(text in cgats_text()) {
        match uplift_formats::read_cgats(&text, "fuzz.ti3") {
            Ok((constraints, report)) => {
                prop_assert!(!report.summary().is_empty());
                for c in constraints {
                    prop_assert!(c.reflectance.iter().all(|v| (0.0..=1.0).contains(v)));
                }
            }
            Err(e) => prop_assert!(e.to_string().starts_with("fuzz.ti3")),
        }
    }

    #[test]
    fn constraint_readers_never_panic(text in reader_text()) {
        for read in [
            uplift_formats::read_csv,
            uplift_formats::read_art,
            uplift_formats::read_cxf,
            uplift_formats::read_cgats,
        ] {
            match read(&text, "fuzz") {
                Ok((constraints, report)) => {
                    prop_assert!(!report.summary().is_empty());
                    for c in constraints {
                        prop_assert!(c.reflectance.iter().all(|v| (0.0..=1.0).contains(v)));
                    }
                }
                Err(e) => prop_assert!(!e.to_string().is_empty()),
            }
        }
    }

    #[test]
    fn model_loader_refuses_damage_without_panicking(
        flips in prop::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 1..8),
        cut in any::<prop::sample::Index>(),
        truncate in any::<bool>(),
    ) {
        let bytes = model_bytes();
        let mut payload = bytes[24..].to_vec();
        for (at, mask) in &flips {
            let i = at.index(payload.len());
            payload[i] ^= mask;
        }
        if truncate {
            payload.truncate(cut.index(payload.len()));
        }
        // Either a clear error, or (a flip in a value that stays valid) a model that answers.
        match Model::from_bytes(&reframe(bytes, &payload)) {
            Ok(m) => {
                let mut s = [0f32; 81];
                m.uplift([0.2, 0.4, 0.6], &mut s);
                prop_assert!(s.iter().all(|v| v.is_finite()));
            }
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
        // Unframed damage is caught by the frame (checksum, length) before any decoding.
        let mut raw = bytes.to_vec();
        let i = flips[0].0.index(raw.len());
        raw[i] ^= flips[0].1;
        prop_assert!(Model::from_bytes(&raw).is_err());
    }

    #[test]
    fn wavelength_grids_are_valid_or_refused(text in "[0-9.eE+\\-:]{0,30}|\\PC{0,30}") {
        match WavelengthGrid::parse(&text) {
            Ok(g) => {
                prop_assert!((1..=uplift_spectral::spectrum::MAX_GRID_SAMPLES).contains(&g.len()));
                let w = g.wavelengths();
                prop_assert!(w.iter().all(|l| (380.0..=780.0 + 1e-6).contains(l)));
            }
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }
}
