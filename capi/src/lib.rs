//! The C library of uplift: rgb2spec's three calls (load, fetch, eval) over a fitted model.
//!
//! ```c
//! UpliftStatus status;
//! UpliftModel *model = uplift_model_load("munsell.uplift", &status);
//! UpliftLookup lookup;
//! float rgb[3] = {0.2f, 0.4f, 0.6f};
//! if (uplift_fetch(model, rgb, UPLIFT_SRGB, &lookup) == UPLIFT_OK) {
//!     float value = uplift_eval(&lookup, 550.0f);
//! }
//! uplift_model_free(model);
//! ```
//!
//! Emission models (`uplift fit --emission`) have their own three calls:
//! [`uplift_emission_load`], [`uplift_emission_spectrum`] (linear RGB radiance, unbounded, →
//! 81 `double` samples whose RGB is the input's) and [`uplift_emission_free`].
//!
//! Errors are [`UpliftStatus`] codes, with the message of the last failure on the calling thread
//! from [`uplift_error_message`]. No entry point panics across the boundary: each catches, and a
//! caught panic is [`UpliftStatus::UPLIFT_INTERNAL`]. A model is immutable once loaded and may be
//! shared between threads; a lookup borrows its model, which must outlive it.

#![allow(clippy::missing_safety_doc)]

use std::cell::RefCell;
use std::ffi::{c_char, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use uplift_model::model::{
    eval_samples, Corners, Lookup, ModelError, QueryError, RgbInput, Source,
};
use uplift_model::Model;
use uplift_spectral::colour::RgbForm;
use uplift_spectral::spectrum::N_SAMPLES;

/// Samples of the standard grid: 380–780 nm at 5 nm.
pub const UPLIFT_SAMPLES: usize = 81;

/// Shortest wavelength of the grid, nm.
pub const UPLIFT_LAMBDA_MIN: f32 = 380.0;

/// Spacing of the grid, nm.
pub const UPLIFT_LAMBDA_STEP: f32 = 5.0;

/// How the three numbers of an RGB relate to light (one of the `UPLIFT_LINEAR`, `UPLIFT_SRGB`,
/// `UPLIFT_SRGB8` constants).
pub type UpliftEncoding = i32;

/// Linear RGB of the model's gamut, each channel in [0, 1].
pub const UPLIFT_LINEAR: UpliftEncoding = 0;

/// RGB through the sRGB transfer curve, each channel in [0, 1].
pub const UPLIFT_SRGB: UpliftEncoding = 1;

/// An 8-bit sRGB texel given as floats: each channel an integer 0–255 (texels at a constraint's
/// rounded RGB uplift into its family, as in the texture pipeline).
pub const UPLIFT_SRGB8: UpliftEncoding = 2;

/// What a call did: `UPLIFT_OK`, or why not (the message: [`uplift_error_message`]).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(non_camel_case_types)]
pub enum UpliftStatus {
    /// Success.
    UPLIFT_OK = 0,
    /// A required pointer argument is NULL.
    UPLIFT_NULL_ARGUMENT = 1,
    /// The model file cannot be read (missing, unreadable, path not UTF-8).
    UPLIFT_IO = 2,
    /// The file is not a valid model (not a model, other version, truncated, corrupted).
    UPLIFT_BAD_FILE = 3,
    /// An RGB channel is NaN, infinite or outside its range.
    UPLIFT_BAD_RGB = 4,
    /// The colour lies outside a scene model fitted with `--outside error`.
    UPLIFT_UNMODELLED = 5,
    /// The encoding is not one of the `UPLIFT_*` encodings.
    UPLIFT_BAD_ENCODING = 6,
    /// The lookup's corner indices do not belong to its model (overwritten or uninitialised).
    UPLIFT_BAD_LOOKUP = 7,
    /// An internal error (a caught panic); please report it.
    UPLIFT_INTERNAL = 8,
}

/// A loaded emission model (opaque). Immutable; safe to share between threads.
pub struct UpliftEmission {
    model: uplift_emission::EmissionModel,
}

/// A loaded model (opaque). Immutable; safe to share between threads.
pub struct UpliftModel {
    model: Model,
}

/// A fetched colour, filled by [`uplift_fetch`]: the leaf's 8 corners and their trilinear
/// weights, or (`owned` = 1) a spectrum computed for this colour. Plain data owned by the caller;
/// it refers to its model, which must outlive it.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct UpliftLookup {
    /// The model the corners belong to.
    pub model: *const UpliftModel,
    /// Corner indices into the model's vertex cache.
    pub corners: [u32; 8],
    /// Trilinear weights of the corners.
    pub weights: [f32; 8],
    /// Index of the constraint whose leaf the colour fell in, or -1.
    pub constraint: i32,
    /// 1 when the colour lies in the model's region, 0 outside a scene model's.
    pub modelled: u8,
    /// 1 when `spectrum` holds the values (corners unused), 0 when the corners do.
    pub owned: u8,
    /// The 81 samples when `owned` is 1.
    pub spectrum: [f32; UPLIFT_SAMPLES],
}

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

fn set_error(message: &str) {
    let text = CString::new(message.replace('\0', " ")).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = text);
}

fn fail(status: UpliftStatus, message: &str) -> UpliftStatus {
    set_error(message);
    status
}

/// Runs `f`, turning a panic into [`UpliftStatus::UPLIFT_INTERNAL`].
fn guarded(f: impl FnOnce() -> UpliftStatus) -> UpliftStatus {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|_| {
        fail(
            UpliftStatus::UPLIFT_INTERNAL,
            "internal error (caught panic)",
        )
    })
}

/// Opens the file named by the C string `path` with `open` and hands the result to C as a box:
/// NULL on failure, the status in `*status` when `status` is not NULL (and the message in
/// [`uplift_error_message`]).
///
/// # Safety
/// `path` is NULL or a NUL-terminated string; `status` is NULL or points to writable storage.
unsafe fn load_with<T>(
    path: *const c_char,
    status: *mut UpliftStatus,
    open: impl FnOnce(&str) -> Result<T, UpliftStatus>,
) -> *mut T {
    let mut loaded = std::ptr::null_mut();
    let s = guarded(|| {
        if path.is_null() {
            return fail(UpliftStatus::UPLIFT_NULL_ARGUMENT, "path is NULL");
        }
        // SAFETY: the caller passes a NUL-terminated string.
        let Ok(p) = unsafe { CStr::from_ptr(path) }.to_str() else {
            return fail(UpliftStatus::UPLIFT_IO, "path is not UTF-8");
        };
        match open(p) {
            Ok(v) => {
                loaded = Box::into_raw(Box::new(v));
                UpliftStatus::UPLIFT_OK
            }
            Err(s) => s,
        }
    });
    if !status.is_null() {
        // SAFETY: a non-NULL `status` points to writable storage.
        unsafe { *status = s };
    }
    loaded
}

/// Frees a box from [`load_with`] (NULL is ignored).
///
/// # Safety
/// `ptr` is NULL or came from [`load_with`] with the same `T`, and is freed once.
unsafe fn free_boxed<T>(ptr: *mut T) {
    if !ptr.is_null() {
        let _ = catch_unwind(AssertUnwindSafe(|| {
            // SAFETY: the caller's promise.
            drop(unsafe { Box::from_raw(ptr) })
        }));
    }
}

/// The message of the last failed call on this thread (empty if none). Valid until the next
/// failing call on the same thread; never NULL.
#[no_mangle]
pub extern "C" fn uplift_error_message() -> *const c_char {
    catch_unwind(|| LAST_ERROR.with(|e| e.borrow().as_ptr())).unwrap_or(c"".as_ptr())
}

/// Loads a model file. Returns NULL on failure, with the reason in `*status` (when `status` is
/// not NULL) and [`uplift_error_message`]. Free the model with [`uplift_model_free`].
#[no_mangle]
pub unsafe extern "C" fn uplift_model_load(
    path: *const c_char,
    status: *mut UpliftStatus,
) -> *mut UpliftModel {
    // SAFETY: the caller's promises on `path` and `status` are load_with's.
    unsafe {
        load_with(path, status, |p| match Model::load(Path::new(p)) {
            Ok(model) => Ok(UpliftModel { model }),
            Err(e @ ModelError::Io { .. }) => Err(fail(UpliftStatus::UPLIFT_IO, &e.to_string())),
            Err(e) => Err(fail(UpliftStatus::UPLIFT_BAD_FILE, &format!("{p}: {e}"))),
        })
    }
}

/// Frees a model from [`uplift_model_load`] (NULL is ignored). Lookups of it become invalid.
#[no_mangle]
pub unsafe extern "C" fn uplift_model_free(model: *mut UpliftModel) {
    // SAFETY: `model` came from `uplift_model_load` (load_with) and is freed once.
    unsafe { free_boxed(model) }
}

/// The checked input of a C triple.
fn input(rgb: [f32; 3], encoding: UpliftEncoding) -> Result<RgbInput, UpliftStatus> {
    let v = rgb.map(f64::from);
    match form(encoding)? {
        RgbForm::Fractions(e) => Ok(RgbInput::encoded(v, e)),
        RgbForm::Srgb8 => {
            let mut q = [0u8; 3];
            for ((o, &c), name) in q.iter_mut().zip(&v).zip(["r", "g", "b"]) {
                if !RgbForm::Srgb8.admits(c) {
                    return Err(fail(
                        UpliftStatus::UPLIFT_BAD_RGB,
                        &format!("channel {name} = {c} is not an integer in [0, 255]"),
                    ));
                }
                *o = c as u8;
            }
            Ok(RgbInput::Srgb8(q))
        }
    }
}

/// The encoding an `UPLIFT_*` constant stands for.
fn form(encoding: UpliftEncoding) -> Result<RgbForm, UpliftStatus> {
    match encoding {
        UPLIFT_LINEAR => Ok(RgbForm::LINEAR),
        UPLIFT_SRGB => Ok(RgbForm::SRGB),
        UPLIFT_SRGB8 => Ok(RgbForm::Srgb8),
        other => Err(fail(
            UpliftStatus::UPLIFT_BAD_ENCODING,
            &format!("encoding {other} is not UPLIFT_LINEAR, UPLIFT_SRGB or UPLIFT_SRGB8"),
        )),
    }
}

/// Writes a Rust lookup into the C one.
fn store(model: *const UpliftModel, l: &Lookup<'_>, out: &mut UpliftLookup) {
    out.model = model;
    out.constraint = l.hit.constraint.map_or(-1, |k| k as i32);
    out.modelled = l.hit.modelled as u8;
    match &l.source {
        Source::Corners(c) => {
            out.corners = c.index();
            out.weights = c.weight();
            out.owned = 0;
        }
        Source::Spectrum(s) => {
            out.corners = [0; 8];
            out.weights = [0.0; 8];
            out.spectrum = *s;
            out.owned = 1;
        }
    }
}

/// Fetches an RGB (`rgb[3]`, written with `encoding`) into `*lookup`: the checked entry point,
/// as the service and CLI use it. On failure `*lookup` is left unchanged.
#[no_mangle]
pub unsafe extern "C" fn uplift_fetch(
    model: *const UpliftModel,
    rgb: *const f32,
    encoding: UpliftEncoding,
    lookup: *mut UpliftLookup,
) -> UpliftStatus {
    guarded(|| {
        if model.is_null() || rgb.is_null() || lookup.is_null() {
            return fail(
                UpliftStatus::UPLIFT_NULL_ARGUMENT,
                "model, rgb and lookup must not be NULL",
            );
        }
        // SAFETY: non-NULL pointers to a model, 3 floats and a writable lookup.
        let (m, rgb, out) = unsafe {
            (
                &(*model).model,
                std::ptr::read(rgb as *const [f32; 3]),
                &mut *lookup,
            )
        };
        let input = match input(rgb, encoding) {
            Ok(i) => i,
            Err(s) => return s,
        };
        match m.query(input) {
            Ok(l) => {
                store(model, &l, out);
                UpliftStatus::UPLIFT_OK
            }
            Err(e @ QueryError::Rgb(_)) => fail(UpliftStatus::UPLIFT_BAD_RGB, &e.to_string()),
            Err(e @ QueryError::Unmodelled(_)) => {
                fail(UpliftStatus::UPLIFT_UNMODELLED, &e.to_string())
            }
        }
    })
}

/// Where a C lookup's values come from.
enum Values<'a> {
    Samples(&'a [f32; N_SAMPLES]),
    Corners(Corners<'a>),
}

impl Values<'_> {
    #[inline(always)]
    fn at(&self, lambda: f32) -> f32 {
        match self {
            Values::Samples(s) => eval_samples(s, lambda),
            Values::Corners(c) => c.eval(lambda),
        }
    }
}

/// The values of a C lookup, checked (non-NULL, corners of its model). The corner indices are
/// checked on every call, not once at fetch: the lookup is plain data the caller owns, and a
/// validity stamp set at fetch could be copied along with overwritten indices. The check is 8
/// compares (no measurable time in the overhead bench); the model pointer cannot be checked.
#[inline(always)]
fn values<'a>(lookup: *const UpliftLookup) -> Result<Values<'a>, UpliftStatus> {
    if lookup.is_null() {
        return Err(fail(UpliftStatus::UPLIFT_NULL_ARGUMENT, "lookup is NULL"));
    }
    // SAFETY: a non-NULL lookup filled by `uplift_fetch`.
    let l = unsafe { &*lookup };
    if l.owned != 0 {
        return Ok(Values::Samples(&l.spectrum));
    }
    if l.model.is_null() {
        return Err(fail(UpliftStatus::UPLIFT_BAD_LOOKUP, "lookup has no model"));
    }
    // SAFETY: the model outlives its lookups (documented).
    let m = unsafe { &(*l.model).model };
    m.corners(l.corners, l.weights)
        .map(Values::Corners)
        .ok_or_else(|| {
            fail(
                UpliftStatus::UPLIFT_BAD_LOOKUP,
                "lookup corners do not belong to its model",
            )
        })
}

/// The reflectance at `lambda` nm (linear between the 5 nm samples, clamped to 380–780 nm).
/// NaN for a NULL or invalid lookup, or a NaN wavelength.
#[no_mangle]
pub unsafe extern "C" fn uplift_eval(lookup: *const UpliftLookup, lambda: f32) -> f32 {
    catch_unwind(|| values(lookup).map_or(f32::NAN, |v| v.at(lambda))).unwrap_or(f32::NAN)
}

/// The reflectance at each of the `n` wavelengths `lambda` into `out[n]`.
#[no_mangle]
pub unsafe extern "C" fn uplift_eval_many(
    lookup: *const UpliftLookup,
    lambda: *const f32,
    n: usize,
    out: *mut f32,
) -> UpliftStatus {
    guarded(|| {
        if n > 0 && (lambda.is_null() || out.is_null()) {
            return fail(
                UpliftStatus::UPLIFT_NULL_ARGUMENT,
                "lambda and out must not be NULL",
            );
        }
        let v = match values(lookup) {
            Ok(v) => v,
            Err(s) => return s,
        };
        if n == 0 {
            return UpliftStatus::UPLIFT_OK;
        }
        // SAFETY: `n` readable wavelengths and `n` writable outputs.
        let (lambda, out) = unsafe {
            (
                std::slice::from_raw_parts(lambda, n),
                std::slice::from_raw_parts_mut(out, n),
            )
        };
        match v {
            // The Rust API's own loop (corner spectra taken once for all wavelengths).
            Values::Corners(c) => c.eval_many(lambda, out),
            Values::Samples(s) => {
                for (o, &l) in out.iter_mut().zip(lambda) {
                    *o = eval_samples(s, l);
                }
            }
        }
        UpliftStatus::UPLIFT_OK
    })
}

/// The 81 samples of the standard grid (380–780 nm at 5 nm) into `out[81]`.
#[no_mangle]
pub unsafe extern "C" fn uplift_eval_grid(
    lookup: *const UpliftLookup,
    out: *mut f32,
) -> UpliftStatus {
    guarded(|| {
        if lookup.is_null() || out.is_null() {
            return fail(
                UpliftStatus::UPLIFT_NULL_ARGUMENT,
                "lookup and out must not be NULL",
            );
        }
        // SAFETY: 81 writable floats.
        let out = unsafe { &mut *(out as *mut [f32; N_SAMPLES]) };
        match values(lookup) {
            Ok(Values::Samples(s)) => *out = *s,
            Ok(Values::Corners(c)) => c.eval_grid(out),
            Err(s) => return s,
        }
        UpliftStatus::UPLIFT_OK
    })
}

/// Number of constraints in the model (0 for NULL).
#[no_mangle]
pub unsafe extern "C" fn uplift_model_constraint_count(model: *const UpliftModel) -> usize {
    if model.is_null() {
        return 0;
    }
    // SAFETY: a non-NULL model from `uplift_model_load`.
    catch_unwind(|| unsafe { &*model }.model.constraints().len()).unwrap_or(0)
}

const _: () = {
    const fn shareable<T: Send + Sync>() {}
    shareable::<UpliftModel>();
    assert!(UPLIFT_SAMPLES == N_SAMPLES);
};

/// Loads an emission model file (`uplift fit --emission`). Returns NULL on failure, with the
/// reason in `*status` (when not NULL) and [`uplift_error_message`]. Free it with
/// [`uplift_emission_free`].
#[no_mangle]
pub unsafe extern "C" fn uplift_emission_load(
    path: *const c_char,
    status: *mut UpliftStatus,
) -> *mut UpliftEmission {
    use uplift_emission::{EmissionError, EmissionModel};
    // SAFETY: the caller's promises on `path` and `status` are load_with's.
    unsafe {
        load_with(path, status, |p| match EmissionModel::load(Path::new(p)) {
            Ok(model) => Ok(UpliftEmission { model }),
            Err(e @ EmissionError::Io { .. }) => Err(fail(UpliftStatus::UPLIFT_IO, &e.to_string())),
            Err(e) => Err(fail(UpliftStatus::UPLIFT_BAD_FILE, &format!("{p}: {e}"))),
        })
    }
}

/// Frees an emission model from [`uplift_emission_load`] (NULL is ignored).
#[no_mangle]
pub unsafe extern "C" fn uplift_emission_free(model: *mut UpliftEmission) {
    // SAFETY: `model` came from `uplift_emission_load` (load_with) and is freed once.
    unsafe { free_boxed(model) }
}

/// The emission spectrum of linear RGB radiance `rgb[3]` (the model's space, ≥ 0, unbounded)
/// into `out[UPLIFT_SAMPLES]` (380–780 nm at 5 nm): its RGB is `rgb`, and at a lamp's
/// chromaticity it is the lamp. Zero, negative, NaN or infinite radiance is
/// `UPLIFT_BAD_RGB`, a chromaticity outside the model's domain `UPLIFT_UNMODELLED`; `out` is
/// then left unchanged.
#[no_mangle]
pub unsafe extern "C" fn uplift_emission_spectrum(
    model: *const UpliftEmission,
    rgb: *const f64,
    out: *mut f64,
) -> UpliftStatus {
    use uplift_emission::EmissionError;
    guarded(|| {
        if model.is_null() || rgb.is_null() || out.is_null() {
            return fail(
                UpliftStatus::UPLIFT_NULL_ARGUMENT,
                "model, rgb or out is NULL",
            );
        }
        // SAFETY: `model` came from `uplift_emission_load`; `rgb` points to 3 doubles.
        let (m, v) = unsafe { (&(*model).model, *(rgb as *const [f64; 3])) };
        match m.spectrum(v) {
            Ok(s) => {
                // SAFETY: `out` points to UPLIFT_SAMPLES writable doubles.
                unsafe { std::ptr::copy_nonoverlapping(s.as_ptr(), out, N_SAMPLES) };
                UpliftStatus::UPLIFT_OK
            }
            Err(e @ EmissionError::Outside { .. }) => {
                fail(UpliftStatus::UPLIFT_UNMODELLED, &e.to_string())
            }
            Err(e) => fail(UpliftStatus::UPLIFT_BAD_RGB, &e.to_string()),
        }
    })
}
