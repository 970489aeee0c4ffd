//! What goes wrong with emission models: bad radiance, bad lamps, bad files.

/// An emission model's error.
#[derive(Debug, thiserror::Error)]
pub enum EmissionError {
    /// The RGB asked for is no radiance: zero, negative, NaN or infinite.
    #[error("radiance RGB ({r}, {g}, {b}) is {why}; an emission's RGB must be finite, ≥ 0 and not all 0", r = rgb[0], g = rgb[1], b = rgb[2])]
    Radiance { rgb: [f64; 3], why: &'static str },
    /// The RGB's chromaticity lies outside the chromaticities the model covers.
    #[error("radiance RGB ({r}, {g}, {b}) has chromaticity rg ({cr:.6}, {cg:.6}), outside the {gamut} model's domain (no non-negative spectrum was fitted there)", r = rgb[0], g = rgb[1], b = rgb[2], cr = chroma[0], cg = chroma[1])]
    Outside {
        rgb: [f64; 3],
        chroma: [f64; 2],
        gamut: &'static str,
    },
    /// A measured spectrum cannot be a constraint.
    #[error("lamp {name:?}: {why}")]
    Lamp { name: String, why: String },
    /// Two lamps sit at (nearly) one chromaticity: only one spectrum can be exact there.
    #[error("lamps {a:?} and {b:?} have chromaticities {distance:.2e} apart in rg (less than {min:.0e}): one spectrum per chromaticity; drop one of them")]
    Conflict {
        a: String,
        b: String,
        distance: f64,
        min: f64,
    },
    /// The smooth-spectrum solver failed.
    #[error("smooth spectrum at rg ({r:.4}, {g:.4}): {detail}", r = at[0], g = at[1])]
    Solver { at: [f64; 2], detail: String },
    /// Not an emission model file.
    #[error("not an emission model file (no UPLIFTEM magic)")]
    NotAModel,
    /// A version this build does not read.
    #[error(
        "emission model file version {found}; this build reads version {}",
        crate::file::VERSION
    )]
    Version { found: u32 },
    /// The file ends early.
    #[error("emission model file is truncated: {0}")]
    Truncated(String),
    /// The payload does not match its checksum.
    #[error("emission model file is corrupt: checksum mismatch")]
    Checksum,
    /// The content does not hang together.
    #[error("emission model file is inconsistent: {0}")]
    Inconsistent(String),
    /// Reading or writing the file.
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
}
