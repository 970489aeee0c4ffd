//! The emission calls of the C library: load, spectrum (RGB kept, lamps exact), refusals, free.

use std::ffi::{CStr, CString};
use uplift::{
    uplift_emission_free, uplift_emission_load, uplift_emission_spectrum, uplift_error_message,
    UpliftStatus,
};
use uplift_emission::{builtin_lamps, EmissionModel};
use uplift_spectral::colour::Gamut;

fn message() -> String {
    // SAFETY: the message is a NUL-terminated string the library keeps alive.
    unsafe { CStr::from_ptr(uplift_error_message()) }
        .to_string_lossy()
        .into_owned()
}

#[test]
fn spectra_through_the_c_calls() {
    let dir = std::env::temp_dir().join(format!("uplift-capi-emission-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("lights.uplift");
    let model = EmissionModel::fit(Gamut::Srgb, &builtin_lamps()).unwrap();
    model.save(&path).unwrap();
    let c_path = CString::new(path.display().to_string()).unwrap();
    let mut status = UpliftStatus::UPLIFT_INTERNAL;
    // SAFETY: valid NUL-terminated path and status pointer.
    let m = unsafe { uplift_emission_load(c_path.as_ptr(), &mut status) };
    assert_eq!(status, UpliftStatus::UPLIFT_OK);
    assert!(!m.is_null());
    let f11 = builtin_lamps()
        .into_iter()
        .find(|l| l.name == "F11")
        .unwrap();
    let rgb = (model.space().rgb(&f11.spd) * 1e5).to_array();
    let mut out = [f64::NAN; 81];
    // SAFETY: 3 doubles in, 81 out.
    let s = unsafe { uplift_emission_spectrum(m, rgb.as_ptr(), out.as_mut_ptr()) };
    assert_eq!(s, UpliftStatus::UPLIFT_OK);
    let peak = f11.spd.iter().cloned().fold(0.0, f64::max) * 1e5;
    for (o, w) in out.iter().zip(&f11.spd) {
        assert!((o - w * 1e5).abs() <= 1e-9 * peak);
    }
    for (bad, word) in [
        ([0.0; 3], "zero"),
        ([1.0, -1.0, 1.0], "negative"),
        ([f64::NAN, 1.0, 1.0], "NaN"),
    ] {
        let mut untouched = [7.0; 81];
        // SAFETY: as above.
        let s = unsafe { uplift_emission_spectrum(m, bad.as_ptr(), untouched.as_mut_ptr()) };
        assert_eq!(s, UpliftStatus::UPLIFT_BAD_RGB);
        assert!(message().contains(word), "{}", message());
        assert!(untouched.iter().all(|v| *v == 7.0));
    }
    // SAFETY: NULL arguments are refused, not dereferenced.
    let s = unsafe { uplift_emission_spectrum(m, std::ptr::null(), out.as_mut_ptr()) };
    assert_eq!(s, UpliftStatus::UPLIFT_NULL_ARGUMENT);
    // SAFETY: `m` came from uplift_emission_load; freed once.
    unsafe { uplift_emission_free(m) };
    // A reflectance model's magic is not an emission model's.
    std::fs::write(&path, b"UPLIFTOC plus junk").unwrap();
    // SAFETY: as above.
    let m = unsafe { uplift_emission_load(c_path.as_ptr(), &mut status) };
    assert!(m.is_null());
    assert_eq!(status, UpliftStatus::UPLIFT_BAD_FILE);
    let _ = std::fs::remove_dir_all(&dir);
}
