//! The model file: an explicit, versioned layout of little-endian sections.
//!
//! ```text
//! magic "UPLIFTOC" | version u32 | payload length u64 | CRC-32 of the payload u32 | payload
//! payload = section*,  section = tag [u8; 4] | length u64 | bytes
//! ```
//!
//! Sections of version 3 (required unless marked):
//! - `CONF`: the fit settings ([`FitConfig`]) and the outside policy, field by field; a model
//!   whose field is direct ends it with the byte 1.
//! - `BASE`: base vertex count, a bitmask of the fitted vertices, then per fitted vertex its 3
//!   coefficients (`f64`) and its fitting distance (`f32`). Scene models leave vertices unfitted.
//! - `TREE`: the tree's shape ([`Octree::shape`](crate::tree::Octree::shape)).
//! - `CONS`: the constraints: name, source, RGB, leaf depth, support radius and spectrum
//!   (moment coefficients as `f64`, or samples as `f32`).
//! - `CELL` (optional): the modelled base cells of a scene model.
//! - `REPT` (optional): the fit report as JSON. Diagnostics may gain or rename fields: a report
//!   that does not parse is replaced by an empty one, and the model still loads.
//! - `TABL` (optional, last; [`FileForm::WithCache`]): what loading builds for queries (the
//!   tree's tables, the vertex cache), aligned for mapping, so a load copies it instead of
//!   building it (`file/tables.rs`).
//!
//! Unknown sections are skipped, so a later version can add optional ones. Strings are a `u32`
//! byte count and UTF-8. Version 2 files (bincode of the fit's structs) are still read (`file/v2.rs`).

use super::config::{FieldKind, FitConfig, OutsidePolicy};
use super::loaded::{Model, ModelData};
use super::report::FitReport;
use super::types::{ModelError, StoredConstraint, FORMAT_VERSION, MAGIC};
use crate::base_grid::FitOptions;
use crate::represent::Representation;
use memmap2::Mmap;
use std::path::Path;
use std::sync::Arc;
use uplift_spectral::colour::Gamut;

mod bytes;
mod tables;

pub(in crate::model) use bytes::{put_f64, put_str, put_u32, put_u64, Reader};
mod v2;

pub(super) use tables::Prebuilt;

/// What a model file holds besides the model itself.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FileForm {
    /// The model alone: the smallest file (1.9 MB for Munsell); loading builds the cache.
    #[default]
    Compact,
    /// The model and what loading builds for queries (a `TABL` section: the tree's tables and
    /// 162 bytes per vertex, 89 MB for Munsell), which a load copies instead of building: for
    /// models loaded often.
    WithCache,
}

/// Bytes before the payload: magic, version, payload length (`u64`) and its CRC-32.
const HEADER: usize = 24;
/// Tag of a direct field's stored form (`DFLD`: its build number, then
/// [`super::direct`]'s layout).
const DIRECT_TAG: &[u8; 4] = b"DFLD";
/// Largest payload read (1 GiB): a guard against a corrupt length.
const MAX_PAYLOAD: u64 = 1 << 30;

impl Model {
    /// Serialises to the file layout of [`FORMAT_VERSION`] (see the module documentation),
    /// [`FileForm::Compact`].
    pub fn to_bytes(&self) -> Result<Vec<u8>, ModelError> {
        self.to_bytes_as(FileForm::Compact)
    }

    /// Serialises to the file layout of [`FORMAT_VERSION`] in the form `form`. A direct field's
    /// cache, or one past the largest payload read, is not stored (it is built at load).
    pub fn to_bytes_as(&self, form: FileForm) -> Result<Vec<u8>, ModelError> {
        let d = &self.data;
        // The header, with the payload's length and checksum filled in once the sections are
        // written after it (one buffer: a library's file is tens of megabytes).
        let mut out = Vec::with_capacity(HEADER + d.shape.len() + 64 * d.constraints.len());
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        let len_at = out.len();
        out.extend_from_slice(&[0; 12]);
        debug_assert_eq!(out.len(), HEADER);
        section(&mut out, b"CONF", &encode_config(&d.config, d.outside));
        section(
            &mut out,
            b"BASE",
            &encode_base(&d.base_coeffs, &d.base_distance),
        );
        section(&mut out, b"TREE", &d.shape);
        section(&mut out, b"CONS", &encode_constraints(&d.constraints));
        if let Some(cells) = &d.modelled_cells {
            let mut w = Vec::with_capacity(4 + 4 * cells.len());
            put_u32(&mut w, cells.len() as u32);
            cells.iter().for_each(|&c| put_u32(&mut w, c));
            section(&mut out, b"CELL", &w);
        }
        let report = serde_json::to_vec(&d.report)
            .map_err(|e| ModelError::Inconsistent(format!("cannot encode the report: {e}")))?;
        section(&mut out, b"REPT", &report);
        let cache_bytes = std::mem::size_of_val(&self.spectra[..]) as u64;
        if form == FileForm::WithCache && (out.len() as u64 + cache_bytes) < MAX_PAYLOAD {
            if let Some(field) = &self.direct {
                let mut body = tables::BUILD.to_le_bytes().to_vec();
                field.write(&mut body);
                section(&mut out, DIRECT_TAG, &body);
            }
            tables::write(&mut out, &self.tree, &self.spectra);
        }
        let payload_len = (out.len() - HEADER) as u64;
        let crc = crc32fast::hash(&out[HEADER..]);
        out[len_at..len_at + 8].copy_from_slice(&payload_len.to_le_bytes());
        out[len_at + 8..HEADER].copy_from_slice(&crc.to_le_bytes());
        Ok(out)
    }

    /// Parses a model file (version 3, or version 2), checking everything.
    pub fn from_bytes(bytes: &[u8]) -> Result<Model, ModelError> {
        Model::parse(bytes, None)
    }

    /// [`Model::from_bytes`] of `bytes`, which are `map` when given (the vertex cache is then
    /// read in place).
    fn parse(bytes: &[u8], map: Option<&Arc<Mmap>>) -> Result<Model, ModelError> {
        if bytes.len() < 8 || bytes[..8] != MAGIC {
            return Err(ModelError::NotAModel);
        }
        let mut header = Reader::new(
            bytes
                .get(8..HEADER)
                .ok_or_else(|| ModelError::Truncated("header".into()))?,
        );
        let version = header.u32()?;
        let len = header.u64()?;
        let crc = header.u32()?;
        if version != FORMAT_VERSION && version != 2 {
            return Err(ModelError::Version { found: version });
        }
        let payload = &bytes[HEADER..];
        if len > MAX_PAYLOAD || (payload.len() as u64) < len {
            return Err(ModelError::Truncated(format!(
                "payload has {} of {len} bytes",
                payload.len()
            )));
        }
        if payload.len() as u64 > len {
            return Err(ModelError::Inconsistent(format!(
                "{} bytes after the payload",
                payload.len() as u64 - len
            )));
        }
        if crc32fast::hash(payload) != crc {
            return Err(ModelError::Checksum);
        }
        let (data, mut prebuilt) = if version == 2 {
            (v2::decode(payload)?, Prebuilt::default())
        } else {
            decode_sections(payload)?
        };
        prebuilt.map = map;
        Model::from_data_with(data, prebuilt)
    }

    /// Writes the model to `path` atomically (temporary file, fsync, rename); returns bytes written.
    pub fn save(&self, path: &Path) -> Result<usize, ModelError> {
        self.save_as(path, FileForm::Compact)
    }

    /// Writes the model to `path` in the form `form`, atomically as [`Model::save`].
    pub fn save_as(&self, path: &Path, form: FileForm) -> Result<usize, ModelError> {
        let bytes = self.to_bytes_as(form)?;
        uplift_durable::write_atomic(path, &bytes).map_err(|e| ModelError::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        Ok(bytes.len())
    }

    /// Reads a model from `path`. The file is mapped, not read: a file with its tables
    /// ([`FileForm::WithCache`]) keeps its vertex cache there, read in place and shared by every
    /// process that loads it (so it must not be rewritten in place while loaded; this project
    /// replaces files whole, [`uplift_durable::write_atomic`]). Other files are unmapped once
    /// read.
    pub fn load(path: &Path) -> Result<Model, ModelError> {
        let io = |e| ModelError::Io {
            path: path.display().to_string(),
            source: e,
        };
        let file = std::fs::File::open(path).map_err(io)?;
        // SAFETY: the map is read-only, and its bytes are read as bytes (checked like any
        // file's) and as the vertex cache's `u16` rows; see the method's note on files changed
        // while mapped.
        // Populated: the checksum reads every page, and one call maps them all faster than a
        // fault per page would.
        let map =
            Arc::new(unsafe { memmap2::MmapOptions::new().populate().map(&file) }.map_err(io)?);
        Model::parse(&map, Some(&map))
    }
}

/// Reads the sections of a version-3 payload into the stored data, and its vertex cache if
/// it holds one.
fn decode_sections(payload: &[u8]) -> Result<(ModelData, Prebuilt<'_>), ModelError> {
    let mut r = Reader::new(payload);
    let (mut conf, mut base, mut tree, mut cons, mut cell, mut rept) =
        (None, None, None, None, None, None);
    let mut prebuilt = Prebuilt::default();
    while !r.done() {
        let tag: [u8; 4] = r.take(4)?.try_into().unwrap_or([0; 4]);
        let len = usize::try_from(r.u64()?)
            .map_err(|_| ModelError::Truncated("section length".into()))?;
        let body = r.take(len)?;
        match &tag {
            b"CONF" => conf = Some(body),
            b"BASE" => base = Some(body),
            b"TREE" => tree = Some(body),
            b"CONS" => cons = Some(body),
            b"CELL" => cell = Some(body),
            b"REPT" => rept = Some(body),
            tables::TAG => prebuilt.tables = Some(tables::read(body, HEADER + r.position() - len)?),
            // Of another build: built again.
            DIRECT_TAG if body.get(..4) == Some(&tables::BUILD.to_le_bytes()[..]) => {
                prebuilt.direct = Some(&body[4..]);
            }
            _ => {} // a later version's optional section
        }
    }
    fn need<'a>(s: Option<&'a [u8]>, name: &str) -> Result<&'a [u8], ModelError> {
        s.ok_or_else(|| ModelError::Inconsistent(format!("no {name} section")))
    }
    let (config, outside) = decode_config(need(conf, "CONF")?)?;
    let (base_coeffs, base_distance) = decode_base(need(base, "BASE")?)?;
    let constraints = decode_constraints(need(cons, "CONS")?)?;
    let modelled_cells = match cell {
        None => None,
        Some(b) => {
            let mut r = Reader::new(b);
            let n = r.count(4)?;
            let cells = (0..n).map(|_| r.u32()).collect::<Result<Vec<_>, _>>()?;
            r.finish("CELL")?;
            Some(cells)
        }
    };
    let report = rept
        .and_then(|b| serde_json::from_slice::<FitReport>(b).ok())
        .unwrap_or_default();
    let data = ModelData {
        config,
        base_coeffs,
        base_distance,
        shape: need(tree, "TREE")?.to_vec(),
        constraints,
        modelled_cells,
        outside,
        report,
    };
    Ok((data, prebuilt))
}

fn section(out: &mut Vec<u8>, tag: &[u8; 4], body: &[u8]) {
    out.extend_from_slice(tag);
    put_u64(out, body.len() as u64);
    out.extend_from_slice(body);
}

fn encode_config(c: &FitConfig, outside: OutsidePolicy) -> Vec<u8> {
    // The gamut's code is its place in `Gamut::ALL`.
    let gamut = Gamut::ALL.iter().position(|g| *g == c.gamut).unwrap_or(0) as u8;
    let outside = match outside {
        OutsidePolicy::Sigmoid => 0,
        OutsidePolicy::Error => 1,
    };
    let mut w = vec![gamut, c.base_depth as u8, c.max_depth as u8, outside];
    put_f64(&mut w, c.fit.threshold);
    put_u64(&mut w, c.fit.max_iters);
    put_f64(&mut w, c.coefficient_threshold);
    put_u32(&mut w, c.coefficient_cap as u32);
    put_f64(&mut w, c.influence);
    put_u32(&mut w, c.prefer.len() as u32);
    c.prefer.iter().for_each(|p| put_str(&mut w, p));
    // The field's code ends the section only for a direct field: a cached model's bytes are
    // those of earlier releases, and a release that predates the direct field refuses a direct
    // model (an unexpected byte) instead of building a different field from it.
    if c.field == FieldKind::Direct {
        w.push(1);
    }
    w
}

fn decode_config(b: &[u8]) -> Result<(FitConfig, OutsidePolicy), ModelError> {
    let mut r = Reader::new(b);
    let code = r.u8()?;
    let gamut = *Gamut::ALL
        .get(code as usize)
        .ok_or_else(|| ModelError::Inconsistent(format!("unknown gamut code {code}")))?;
    let base_depth = r.u8()? as u32;
    let max_depth = r.u8()? as u32;
    let outside = match r.u8()? {
        0 => OutsidePolicy::Sigmoid,
        1 => OutsidePolicy::Error,
        p => {
            return Err(ModelError::Inconsistent(format!(
                "unknown outside policy {p}"
            )))
        }
    };
    let fit = FitOptions {
        threshold: r.f64()?,
        max_iters: r.u64()?,
    };
    let coefficient_threshold = r.f64()?;
    let coefficient_cap = r.u32()? as usize;
    let influence = r.f64()?;
    let n = r.count(4)?;
    let prefer = (0..n).map(|_| r.str()).collect::<Result<Vec<_>, _>>()?;
    let field = if r.done() {
        FieldKind::Cached
    } else {
        match r.u8()? {
            1 => FieldKind::Direct,
            f => return Err(ModelError::Inconsistent(format!("unknown field code {f}"))),
        }
    };
    r.finish("CONF")?;
    Ok((
        FitConfig {
            gamut,
            base_depth,
            fit,
            coefficient_threshold,
            coefficient_cap,
            influence,
            prefer,
            max_depth,
            field,
        },
        outside,
    ))
}

/// Base coefficients and distances; unfitted vertices (NaN) are left out, a bitmask says which.
fn encode_base(coeffs: &[[f64; 3]], distance: &[f32]) -> Vec<u8> {
    let mut w = Vec::new();
    put_u64(&mut w, coeffs.len() as u64);
    let mut mask = vec![0u64; coeffs.len().div_ceil(64)];
    for (i, c) in coeffs.iter().enumerate() {
        if !c[0].is_nan() {
            mask[i / 64] |= 1 << (i % 64);
        }
    }
    mask.iter().for_each(|&m| put_u64(&mut w, m));
    for (c, d) in coeffs.iter().zip(distance) {
        if !c[0].is_nan() {
            c.iter().for_each(|&v| put_f64(&mut w, v));
            w.extend_from_slice(&d.to_le_bytes());
        }
    }
    w
}

fn decode_base(b: &[u8]) -> Result<(Vec<[f64; 3]>, Vec<f32>), ModelError> {
    let mut r = Reader::new(b);
    let n = usize::try_from(r.u64()?).unwrap_or(usize::MAX);
    if n > 1 << 28 {
        return Err(ModelError::Inconsistent(format!("{n} base vertices")));
    }
    let mask = (0..n.div_ceil(64))
        .map(|_| r.u64())
        .collect::<Result<Vec<_>, _>>()?;
    let (mut coeffs, mut distance) = (vec![[f64::NAN; 3]; n], vec![f32::NAN; n]);
    for i in 0..n {
        if mask[i / 64] >> (i % 64) & 1 == 1 {
            coeffs[i] = [r.f64()?, r.f64()?, r.f64()?];
            distance[i] = r.f32()?;
        }
    }
    r.finish("BASE")?;
    Ok((coeffs, distance))
}

fn encode_constraints(cs: &[StoredConstraint]) -> Vec<u8> {
    let mut w = Vec::new();
    put_u32(&mut w, cs.len() as u32);
    for c in cs {
        put_str(&mut w, &c.name);
        put_str(&mut w, &c.source);
        c.rgb.iter().for_each(|&v| put_f64(&mut w, v));
        w.push(c.depth);
        put_f64(&mut w, c.radius);
        match &c.representation {
            Representation::Moments(m) => {
                w.push(0);
                put_u32(&mut w, m.len() as u32);
                m.iter().for_each(|&v| put_f64(&mut w, v));
            }
            Representation::Samples(s) => {
                w.push(1);
                put_u32(&mut w, s.len() as u32);
                s.iter().for_each(|v| w.extend_from_slice(&v.to_le_bytes()));
            }
        }
    }
    w
}

fn decode_constraints(b: &[u8]) -> Result<Vec<StoredConstraint>, ModelError> {
    let mut r = Reader::new(b);
    let n = r.count(8)?;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let name = r.str()?;
        let source = r.str()?;
        let rgb = [r.f64()?, r.f64()?, r.f64()?];
        let depth = r.u8()?;
        let radius = r.f64()?;
        let representation = match r.u8()? {
            0 => {
                let k = r.count(8)?;
                Representation::Moments((0..k).map(|_| r.f64()).collect::<Result<_, _>>()?)
            }
            1 => {
                let k = r.count(4)?;
                Representation::Samples((0..k).map(|_| r.f32()).collect::<Result<_, _>>()?)
            }
            t => {
                return Err(ModelError::Inconsistent(format!(
                    "constraint {name}: unknown representation {t}"
                )))
            }
        };
        out.push(StoredConstraint {
            name,
            source,
            representation,
            rgb,
            depth,
            radius,
        });
    }
    r.finish("CONS")?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use uplift_spectral::colour::{delta_e76, Colorimeter, Illuminant};
    use uplift_spectral::spectrum::N_SAMPLES;

    fn v2_file() -> Vec<u8> {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/model-v2-tcs-depth2.uplift"
        );
        std::fs::read(path).expect("the version-2 test model")
    }

    #[test]
    fn version_2_files_still_load_and_rewrite_as_version_3() {
        let bytes = v2_file();
        assert_eq!(u32::from_le_bytes(bytes[8..12].try_into().unwrap()), 2);
        let m = Model::from_bytes(&bytes).expect("version 2 loads");
        assert_eq!(m.constraints().len(), 13);
        assert_eq!(m.data().config.base_depth, 2);
        assert_eq!(m.data().report.constraints_given, 14);
        // The TCS chips come back at their RGB.
        let fl11 = Colorimeter::new(&Illuminant::by_name("FL11").unwrap());
        let mut s = [0f32; N_SAMPLES];
        for (k, c) in m.constraints().iter().enumerate() {
            let measured = c.representation.spectrum().unwrap();
            m.uplift(m.constraint_rgb(k as u32).unwrap().to_array(), &mut s);
            let de = delta_e76(fl11.lab(&measured), fl11.lab_f32(&s));
            assert!(de < 0.1, "{}: {de}", c.name);
        }
        // Written again, it is version 3 and answers alike.
        let v3 = m.to_bytes().unwrap();
        assert_eq!(u32::from_le_bytes(v3[8..12].try_into().unwrap()), 3);
        let back = Model::from_bytes(&v3).unwrap();
        let mut t = [0f32; N_SAMPLES];
        for rgb in [[0.2, 0.4, 0.6], [0.05, 0.01, 0.3]] {
            m.uplift(rgb, &mut s);
            back.uplift(rgb, &mut t);
            assert_eq!(s, t);
        }
        assert_eq!(back.data().report.constraints_given, 14);
    }

    #[test]
    fn a_report_that_does_not_parse_is_dropped_not_fatal() {
        let m = Model::from_bytes(&v2_file()).unwrap();
        let bytes = m.to_bytes().unwrap();
        // Rewrite the payload with a damaged REPT section and a later version's extra section.
        let payload = &bytes[HEADER..];
        let mut r = Reader::new(payload);
        let mut rebuilt = Vec::new();
        while !r.done() {
            let tag: [u8; 4] = r.array().unwrap();
            let len = r.u64().unwrap() as usize;
            let body = r.take(len).unwrap();
            if &tag == b"REPT" {
                section(&mut rebuilt, b"REPT", b"{\"renamed_field\": [1, 2");
                section(&mut rebuilt, b"XTRA", b"anything");
            } else {
                section(&mut rebuilt, &tag, body);
            }
        }
        let mut file = bytes[..8].to_vec();
        file.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        file.extend_from_slice(&(rebuilt.len() as u64).to_le_bytes());
        file.extend_from_slice(&crc32fast::hash(&rebuilt).to_le_bytes());
        file.extend_from_slice(&rebuilt);
        let back = Model::from_bytes(&file).expect("loads without its report");
        assert_eq!(back.data().report.constraints_given, 0);
        assert_eq!(back.constraints().len(), 13);
    }

    #[test]
    fn every_truncation_of_a_section_is_an_error_not_a_panic() {
        let m = Model::from_bytes(&v2_file()).unwrap();
        let bytes = m.to_bytes().unwrap();
        for cut in [25, 40, 100, 1000, bytes.len() - 1] {
            let mut payload = bytes[HEADER..cut.min(bytes.len())].to_vec();
            // Valid frame around a short payload: the sections themselves are cut.
            let mut file = bytes[..12].to_vec();
            file.extend_from_slice(&(payload.len() as u64).to_le_bytes());
            file.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
            file.append(&mut payload);
            assert!(Model::from_bytes(&file).is_err(), "cut at {cut}");
        }
    }
}
