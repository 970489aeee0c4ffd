//! Constraint formats: the measured reflectance sets studios bring, read into
//! [`uplift_model::constraints::Constraint`]s on the standard 380–780 nm / 5 nm grid, each with a
//! [`ReadReport`] that says how many entries were read, which were skipped and why, and what was
//! done to the data (percent scaling, resampling, clamping). Nothing is dropped or altered silently.
//!
//! Modules:
//! - [`report`]: [`ReadReport`], [`Skipped`], the whole-source [`ConstraintError`]s, [`ReadResult`].
//! - [`entry`]: the per-entry check every reader ends in (scale, range, resample, repeated names).
//! - [`csv`]: [`read_csv`], a header row `name,380,385,…` (any regular or irregular grid covering
//!   380–780 nm), then one row per spectrum; comma, semicolon or tab separated (a decimal comma
//!   with semicolons), `"quoted"` names, `#` comment lines.
//! - [`art`]: [`read_art`], ART-style text entries, the thesis's figure 3.1 (`Entry ID : <name>`,
//!   …, samples between `{` and `}`), divided by their `Maximum sample value`.
//! - [`cxf`]: [`read_cxf`], X-Rite CxF3 XML, `Object`s carrying a `ReflectanceSpectrum`.
//! - [`appearance`]: art-directed appearance constraints (an RGB and its colours under other
//!   lights), CSV `name,r,g,b,illuminant,L,a,b` or JSON, into [`AppearanceSpec`]s; strict: a bad
//!   row is an error naming file, line and field.
//! - [`path`]: [`read_path`], a file by extension or content, UTF-8 or UTF-16.
//! - [`builtin`](mod@builtin): [`builtin()`], the sets the `colorimetry` crate ships (Munsell matt atlas, CIE
//!   test colour samples, the 99 CES of CIE 224).
//! - [`merge`](mod@merge): [`merge()`], several sets in order, skipping repeated names and merging identical
//!   spectra.
//! - [`defaults`]: the built-in default model (sRGB, Munsell): its fit and file name.
//!
//! Per-entry rules shared by every reader:
//! - a non-numeric, empty or non-finite sample skips the entry, naming the wavelength;
//! - samples that do not span 380–780 nm (or disagree with the declared count) skip the entry;
//! - values a hair outside `[0, 1]` (down to [`CLAMP_LOW`], up to [`CLAMP_HIGH`]) are clamped and
//!   noted; further out the entry is skipped with the value and wavelength;
//! - a second entry with the same name in one file is skipped (`duplicate name, first at line N`).
//!
//! Whole-file problems (unreadable, empty, no header, broken structure, a grid not covering
//! 380–780 nm, no usable entry at all) are [`ConstraintError`]s. No input makes these readers panic.

pub mod appearance;
pub mod art;
pub mod builtin;
pub mod csv;
pub mod cxf;
pub mod defaults;
pub mod entry;
pub mod merge;
pub mod path;
pub mod report;

pub use appearance::{
    read_appearance_csv, read_appearance_json, read_appearance_path, read_appearance_set,
    solve_appearance, AppearanceSpec,
};
pub use art::read_art;
pub use builtin::{builtin, BUILTIN_SETS};
pub use csv::read_csv;
pub use cxf::read_cxf;
pub use entry::{CLAMP_HIGH, CLAMP_LOW, PERCENT_THRESHOLD};
pub use merge::merge;
pub use path::read_path;
pub use report::{ConstraintError, ReadReport, ReadResult, Skipped};
pub use uplift_model::constraints::{Constraint, IDENTICAL_TOLERANCE};

#[cfg(test)]
mod tests;
