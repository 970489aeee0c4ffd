//! What a reader says about a source: the [`ReadReport`] of what was read, skipped and done,
//! and the [`ConstraintError`]s that stop a whole source.

use std::path::PathBuf;
use uplift_model::constraints::Constraint;

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Skipped {
    /// The entry's name, or `line N` when it has none.
    pub entry: String,
    /// Why it was skipped (with the line, where the source has lines).
    pub reason: String,
}

/// What one reader did with one source.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReadReport {
    /// The file path or `builtin:<set>`.
    pub source: String,
    /// Number of constraints delivered from this source (after [`merge`](crate::merge()), the ones it kept).
    pub read: usize,
    /// Entries not delivered, in the order found.
    pub skipped: Vec<Skipped>,
    /// What was done to the data: percent scaling, resampling, clamping, merging, …
    pub notes: Vec<String>,
    /// Entries measured over less than 380–780 nm and extended to it (`None`: none were).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub extended: Option<Extension>,
}

/// Entries of one source extended to 380–780 nm by repeating their nearest measured value.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Extension {
    /// How many entries were extended.
    pub entries: usize,
    /// The shortest wavelength they were measured at, nm.
    pub first_nm: f64,
    /// The longest wavelength they were measured at, nm.
    pub last_nm: f64,
}

impl ReadReport {
    pub(crate) fn new(source: &str) -> ReadReport {
        ReadReport {
            source: source.to_string(),
            ..Default::default()
        }
    }

    pub(crate) fn skip(&mut self, entry: impl Into<String>, reason: impl Into<String>) {
        self.skipped.push(Skipped {
            entry: entry.into(),
            reason: reason.into(),
        });
    }

    pub(crate) fn note(&mut self, note: impl Into<String>) {
        self.notes.push(note.into());
    }

    /// One line for logs: `file.csv: read 12, skipped 2, 1 note`.
    pub fn summary(&self) -> String {
        let notes = self.notes.len();
        format!(
            "{}: read {}, skipped {}, {} note{}",
            self.source,
            self.read,
            self.skipped.len(),
            notes,
            if notes == 1 { "" } else { "s" }
        )
    }
}

/// Why a whole source could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ConstraintError {
    /// The file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The path asked for.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// The file holds nothing but whitespace (or comments).
    #[error("{file}: the file is empty")]
    Empty {
        /// Source name.
        file: String,
    },
    /// A CSV file whose first row is not `name,<wavelength>,<wavelength>,…`.
    #[error("{file}, line {line}: no header row `name,380,385,…,780`: {detail}")]
    NoHeader {
        /// Source name.
        file: String,
        /// 1-based line.
        line: usize,
        /// What was found instead.
        detail: String,
    },
    /// The structure of the file is broken (bad XML, unbalanced braces, decreasing wavelengths, …).
    #[error("{file}, line {line}: {detail}")]
    Malformed {
        /// Source name.
        file: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        detail: String,
    },
    /// An appearance constraint could not be solved (a target out of reach, an RGB no
    /// reflectance has).
    #[error("{file}, line {line}: {source}")]
    Appearance {
        /// Source name.
        file: String,
        /// First line (CSV) or entry (JSON) of the constraint.
        line: usize,
        /// Why.
        source: uplift_appearance::AppearanceError,
    },
    /// An entry of a JSON list is wrong (JSON has no line numbers once parsed).
    #[error("{file}, entry {entry}: {detail}")]
    Entry {
        /// Source name.
        file: String,
        /// 1-based entry of the list.
        entry: usize,
        /// What is wrong.
        detail: String,
    },
    /// A grid (CSV header, CGATS fields) whose wavelengths do not cover 380–780 nm, with
    /// extension turned off.
    #[error("{file}: the wavelength grid {first}-{last} nm does not cover 380-780 nm")]
    GridRange {
        /// Source name.
        file: String,
        /// First wavelength of the file, nm.
        first: f64,
        /// Last wavelength of the file, nm.
        last: f64,
    },
    /// A grid too short to extend to 380–780 nm.
    #[error(
        "{file}: the wavelength grid {first}-{last} nm does not cover {}-{} nm, the least range \
         extended to 380-780 nm",
        crate::extend::EXTEND_FROM,
        crate::extend::EXTEND_TO
    )]
    ShortGrid {
        /// Source name.
        file: String,
        /// First wavelength of the file, nm.
        first: f64,
        /// Last wavelength of the file, nm.
        last: f64,
    },
    /// The source parsed but yielded no usable entry.
    #[error("{file}: no usable entries ({skipped} skipped){detail}")]
    NoEntries {
        /// Source name.
        file: String,
        /// How many entries were skipped.
        skipped: usize,
        /// The first reasons, or what was looked for.
        detail: String,
    },
    /// [`read_path`](crate::read_path) could not tell the format.
    #[error("{file}: {detail}")]
    UnknownFormat {
        /// Source name.
        file: String,
        /// What was tried.
        detail: String,
    },
    /// [`builtin`](crate::builtin()) was asked for a set it does not know.
    #[error("unknown built-in constraint set {name:?}; known: {known}")]
    UnknownBuiltin {
        /// The name asked for.
        name: String,
        /// The names it knows, comma-separated.
        known: String,
    },
}

/// What the readers return.
pub type ReadResult = Result<(Vec<Constraint>, ReadReport), ConstraintError>;
