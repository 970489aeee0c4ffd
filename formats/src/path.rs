//! Reading a file: bytes to text (UTF-8 or UTF-16), the reader chosen by extension or content.

use crate::art::{art_key_value, read_art_with};
use crate::csv::read_csv_with;
use crate::cxf::read_cxf_with;
use crate::entry::Reading;
use crate::entry::{strip_bom, Quantity};
use crate::extend::Extrapolate;
use crate::instrument::read_cgats_with;
use crate::report::{ConstraintError, ReadResult};
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Format {
    Csv,
    Art,
    Cxf,
    Cgats,
}

/// True for CGATS.17 text: a line opening with `BEGIN_DATA_FORMAT`.
fn is_cgats(text: &str) -> bool {
    text.lines().any(|l| {
        l.split_whitespace()
            .next()
            .is_some_and(|w| w.eq_ignore_ascii_case("BEGIN_DATA_FORMAT"))
    })
}

/// Guesses the format from the content: CGATS, XML, ART entries or a delimited table.
pub(crate) fn sniff(text: &str) -> Option<Format> {
    let t = strip_bom(text).trim_start();
    if is_cgats(t) {
        return Some(Format::Cgats);
    }
    if t.starts_with('<') {
        return Some(Format::Cxf);
    }
    if t.lines()
        .any(|l| art_key_value(l).is_some_and(|(k, _)| k == "entryid"))
    {
        return Some(Format::Art);
    }
    let first = t
        .lines()
        .find(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'))?;
    first.contains([',', ';', '\t']).then_some(Format::Csv)
}

/// Bytes → text: UTF-8 (BOM stripped), UTF-16 with a BOM, else lossy UTF-8 with a note.
pub(crate) fn decode_text(bytes: &[u8]) -> (String, Option<String>) {
    let utf16 = |be: bool| -> String {
        let units: Vec<u16> = bytes
            .get(2..)
            .unwrap_or(&[])
            .chunks_exact(2)
            .map(|c| {
                if be {
                    u16::from_be_bytes([c[0], c[1]])
                } else {
                    u16::from_le_bytes([c[0], c[1]])
                }
            })
            .collect();
        String::from_utf16_lossy(&units)
    };
    match bytes {
        [0xFF, 0xFE, ..] => (
            utf16(false),
            Some("decoded from UTF-16 (little endian)".to_string()),
        ),
        [0xFE, 0xFF, ..] => (
            utf16(true),
            Some("decoded from UTF-16 (big endian)".to_string()),
        ),
        _ => match std::str::from_utf8(bytes) {
            Ok(s) => (strip_bom(s).to_string(), None),
            Err(_) => (
                strip_bom(&String::from_utf8_lossy(bytes)).to_string(),
                Some("file is not valid UTF-8: invalid bytes were replaced by U+FFFD".to_string()),
            ),
        },
    }
}

/// Reads a constraint file, extending spectra short of 380–780 nm ([`Extrapolate::Nearest`]);
/// see [`read_path_with`].
pub fn read_path(path: &Path) -> ReadResult {
    read_path_with(path, Extrapolate::default())
}

/// Reads a constraint file. CGATS.17 content (a `BEGIN_DATA_FORMAT` line: i1Profiler exports,
/// ArgyllCMS `.ti3` and `.sp`) → [`read_cgats`](crate::read_cgats) whatever the extension; else
/// by extension: `.csv`/`.tsv` → [`read_csv`](crate::read_csv), `.art` →
/// [`read_art`](crate::read_art), `.cxf`/`.xml` → [`read_cxf`](crate::read_cxf), `.txt` → ART
/// unless the content is plainly a table or XML; any other extension → by content (XML,
/// `Entry ID :` blocks, delimited). `extrapolate` says what to do with spectra short of
/// 380–780 nm. The report's source is the path as given.
pub fn read_path_with(path: &Path, extrapolate: Extrapolate) -> ReadResult {
    read_path_as(
        path,
        Reading {
            extrapolate,
            quantity: Quantity::Reflectance,
        },
    )
}

/// [`read_path_with`] for either quantity: emission spectra ([`Quantity::Emission`]) are
/// unbounded, and each is read relative to its own peak (no percent detection, no [0, 1] range).
pub fn read_path_as(path: &Path, how: Reading) -> ReadResult {
    let bytes = std::fs::read(path).map_err(|source| ConstraintError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let file = path.display().to_string();
    let (text, decode_note) = decode_text(&bytes);
    if text.trim().is_empty() {
        return Err(ConstraintError::Empty { file });
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let format = match ext.as_deref() {
        _ if is_cgats(&text) => Format::Cgats,
        Some("csv" | "tsv") => Format::Csv,
        Some("cxf" | "xml") => Format::Cxf,
        Some("art") => Format::Art,
        Some("txt") => match sniff(&text) {
            Some(f @ (Format::Csv | Format::Cxf | Format::Cgats)) => f,
            _ => Format::Art,
        },
        _ => sniff(&text).ok_or_else(|| ConstraintError::UnknownFormat {
            file: file.clone(),
            detail: "unknown extension (expected .csv, .txt, .art, .cxf, .xml, .ti3 or .sp) and the content \
                     is neither CGATS.17, XML, ART `Entry ID :` blocks nor a delimited table"
                .to_string(),
        })?,
    };
    let (constraints, mut report) = match format {
        Format::Csv => read_csv_with(&text, &file, how)?,
        Format::Art => read_art_with(&text, &file, how)?,
        Format::Cxf => read_cxf_with(&text, &file, how)?,
        Format::Cgats => read_cgats_with(&text, &file, how)?,
    };
    if let Some(n) = decode_note {
        report.notes.insert(0, n);
    }
    Ok((constraints, report))
}
