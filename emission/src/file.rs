//! The emission model file: versioned, checksummed, checked on load like the reflectance
//! model's.
//!
//! ```text
//! magic "UPLIFTEM" | version u32 | payload length u64 | CRC-32 of the payload u32 | payload
//! payload = gamut u8 | vertex count u32 | vertex*
//! vertex  = kind u8 | name (u32 byte count, UTF-8) | r f64 | g f64 | 81 samples f64
//! ```
//!
//! All little-endian. The triangulation is not stored: it is rebuilt on load (it is a function of
//! the vertices). Loading checks every spectrum is finite and ≥ 0 and sits at its stored
//! chromaticity with RGB sum 1 (to 1e-9).

use crate::error::EmissionError;
use crate::model::EmissionModel;
use crate::space::{chroma_of, EmissionSpace};
use crate::vertex::{Kind, Vertex};
use std::path::Path;
use uplift_spectral::colour::Gamut;
use uplift_spectral::spectrum::N_SAMPLES;

/// The file's first eight bytes.
pub const MAGIC: [u8; 8] = *b"UPLIFTEM";
/// The version this build writes and reads.
pub const VERSION: u32 = 1;
/// Bytes before the payload.
const HEADER: usize = 24;
/// Largest payload read (64 MiB): a guard against a corrupt length.
const MAX_PAYLOAD: u64 = 1 << 26;
/// How far a stored vertex may sit from its spectrum's chromaticity and unit RGB sum.
const TOLERANCE: f64 = 1e-9;

/// True when `bytes` start like an emission model file.
pub fn is_emission_model(bytes: &[u8]) -> bool {
    bytes.len() >= 8 && bytes[..8] == MAGIC
}

impl EmissionModel {
    /// Serialises to the file layout above.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut p = vec![Gamut::ALL
            .iter()
            .position(|g| *g == self.gamut())
            .unwrap_or(0) as u8];
        p.extend_from_slice(&(self.vertices().len() as u32).to_le_bytes());
        for v in self.vertices() {
            p.push(Kind::ALL.iter().position(|k| *k == v.kind).unwrap_or(0) as u8);
            p.extend_from_slice(&(v.name.len() as u32).to_le_bytes());
            p.extend_from_slice(v.name.as_bytes());
            for x in v.at.iter().chain(&v.spectrum) {
                p.extend_from_slice(&x.to_le_bytes());
            }
        }
        let mut out = Vec::with_capacity(HEADER + p.len());
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(p.len() as u64).to_le_bytes());
        out.extend_from_slice(&crc32fast::hash(&p).to_le_bytes());
        out.extend_from_slice(&p);
        out
    }

    /// Parses an emission model file, checking everything.
    pub fn from_bytes(bytes: &[u8]) -> Result<EmissionModel, EmissionError> {
        if !is_emission_model(bytes) {
            return Err(EmissionError::NotAModel);
        }
        let mut h = Reader(bytes.get(8..HEADER).ok_or_else(|| trunc("header"))?);
        let version = h.u32()?;
        let len = h.u64()?;
        let crc = h.u32()?;
        if version != VERSION {
            return Err(EmissionError::Version { found: version });
        }
        let payload = &bytes[HEADER..];
        if len > MAX_PAYLOAD || (payload.len() as u64) < len {
            return Err(trunc(&format!(
                "payload has {} of {len} bytes",
                payload.len()
            )));
        }
        if payload.len() as u64 > len {
            return Err(EmissionError::Inconsistent(format!(
                "{} bytes after the payload",
                payload.len() as u64 - len
            )));
        }
        if crc32fast::hash(payload) != crc {
            return Err(EmissionError::Checksum);
        }
        let mut r = Reader(payload);
        let gamut = *Gamut::ALL
            .get(r.take(1)?[0] as usize)
            .ok_or_else(|| EmissionError::Inconsistent("unknown gamut code".into()))?;
        let space = EmissionSpace::new(gamut);
        let n = r.u32()? as usize;
        // Each vertex takes at least 1 + 4 + 83 · 8 bytes: a count the payload cannot hold is corrupt.
        if n > payload.len() / (5 + 8 * (N_SAMPLES + 2)) {
            return Err(trunc(&format!("{n} vertices")));
        }
        let mut vertices = Vec::with_capacity(n);
        for i in 0..n {
            let kind = *Kind::ALL
                .get(r.take(1)?[0] as usize)
                .ok_or_else(|| EmissionError::Inconsistent(format!("vertex {i}: unknown kind")))?;
            let name_len = r.u32()? as usize;
            let name = std::str::from_utf8(r.take(name_len)?)
                .map_err(|_| EmissionError::Inconsistent(format!("vertex {i}: name not UTF-8")))?
                .to_string();
            let at = [r.f64()?, r.f64()?];
            let mut spectrum = [0.0; N_SAMPLES];
            for s in &mut spectrum {
                *s = r.f64()?;
            }
            let ok = chroma_of(space.rgb(&spectrum)).is_some_and(|(c, sum)| {
                (sum - 1.0).abs() < TOLERANCE
                    && (c[0] - at[0]).abs() < TOLERANCE
                    && (c[1] - at[1]).abs() < TOLERANCE
            });
            if !ok {
                return Err(EmissionError::Inconsistent(format!(
                    "vertex {i} ({name}): its spectrum is not at its chromaticity with RGB sum 1"
                )));
            }
            vertices.push(Vertex {
                kind,
                name,
                at,
                spectrum,
            });
        }
        if !r.0.is_empty() {
            return Err(EmissionError::Inconsistent(format!(
                "{} bytes after the vertices",
                r.0.len()
            )));
        }
        EmissionModel::assemble(space, vertices)
    }

    /// Writes the model to `path` atomically; returns the bytes written.
    pub fn save(&self, path: &Path) -> Result<usize, EmissionError> {
        let bytes = self.to_bytes();
        uplift_durable::write_atomic(path, &bytes).map_err(|source| EmissionError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Ok(bytes.len())
    }

    /// Reads a model from `path`.
    pub fn load(path: &Path) -> Result<EmissionModel, EmissionError> {
        let bytes = std::fs::read(path).map_err(|source| EmissionError::Io {
            path: path.display().to_string(),
            source,
        })?;
        EmissionModel::from_bytes(&bytes)
    }
}

fn trunc(what: &str) -> EmissionError {
    EmissionError::Truncated(what.to_string())
}

/// Little-endian reads off the front of a slice.
struct Reader<'a>(&'a [u8]);

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], EmissionError> {
        if self.0.len() < n {
            return Err(trunc(&format!("{n} bytes wanted, {} left", self.0.len())));
        }
        let (head, tail) = self.0.split_at(n);
        self.0 = tail;
        Ok(head)
    }
    fn u32(&mut self) -> Result<u32, EmissionError> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self) -> Result<u64, EmissionError> {
        let b = self.take(8)?;
        let mut a = [0; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
    fn f64(&mut self) -> Result<f64, EmissionError> {
        Ok(f64::from_bits(self.u64()?))
    }
}
