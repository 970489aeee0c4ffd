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
//! - [`cgats`]: CGATS.17 text cut into tables (keywords, fields, data sets), checked.
//! - [`instrument`]: [`read_cgats`], the spectra of a CGATS.17 table as i1Profiler exports them and
//!   ArgyllCMS writes `.ti3` and `.sp` files.
//! - [`extend`]: every reader's spectra onto 380–780 nm at 5 nm: linear interpolation inside,
//!   short ranges extended by repeating the nearest measured value ([`Extrapolate`]).
//! - [`honour`]: after a fit, how well each file's entries came back ([`honour::source_fits`]).
//! - [`appearance`]: art-directed appearance constraints (an RGB and its colours under other
//!   lights), CSV `name,r,g,b,illuminant,L,a,b` or JSON, into [`AppearanceSpec`]s; strict: a bad
//!   row is an error naming file, line and field.
//! - [`path`]: [`read_path`] and [`read_path_with`], a file by content or extension, UTF-8 or
//!   UTF-16.
//! - [`builtin`](mod@builtin): [`builtin()`], the sets the `colorimetry` crate ships (Munsell matt atlas, CIE
//!   test colour samples, the 99 CES of CIE 224).
//! - [`merge`](mod@merge): [`merge()`], several sets in order, skipping repeated names and merging identical
//!   spectra.
//! - [`defaults`]: the built-in default model (sRGB, Munsell): its fit and file name.
//!
//! Per-entry rules shared by every reader:
//! - a non-numeric, empty or non-finite sample skips the entry, naming the wavelength;
//! - samples that do not span 380–780 nm are extended to it when they span at least 400–700 nm
//!   (noted per file, [`ReadReport::extended`]), unless [`Extrapolate::None`] is asked; shorter
//!   ones (or ones disagreeing with the declared count) skip the entry;
//! - values a hair outside `[0, 1]` (down to [`CLAMP_LOW`], up to [`CLAMP_HIGH`]) are clamped and
//!   noted; further out the entry is skipped with the value and wavelength;
//! - a second entry with the same name in one file is skipped (`duplicate name, first at line N`).
//!
//! Whole-file problems (unreadable, empty, no header, broken structure, a grid not covering
//! 380–780 nm (or 400–700 nm when extending), no usable entry at all) are [`ConstraintError`]s;
//! so is anything wrong in a CGATS file, which is read strictly. No input makes these readers panic.

pub mod appearance;
pub mod art;
pub mod builtin;
pub mod cgats;
pub mod csv;
pub mod cxf;
pub mod defaults;
pub mod entry;
pub mod extend;
pub mod honour;
pub mod instrument;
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
pub use entry::{Quantity, Reading};
pub use entry::{CLAMP_HIGH, CLAMP_LOW, PERCENT_THRESHOLD};
pub use extend::Extrapolate;
pub use instrument::read_cgats;
pub use merge::merge;
pub use path::{read_path, read_path_as, read_path_with};
pub use report::{ConstraintError, Extension, ReadReport, ReadResult, Skipped};
pub use uplift_model::constraints::{Constraint, IDENTICAL_TOLERANCE};

#[cfg(test)]
mod tests;
