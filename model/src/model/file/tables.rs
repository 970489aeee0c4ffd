//! The optional `TABL` section: what loading builds for queries (the clustered tree's tables and
//! the vertex cache), stored so a load copies them instead of building them (1.2 s for the
//! Munsell model on 2 cores).
//!
//! ```text
//! TABL = build u32 | grid depth u32 | vertices u64 | nodes u64 | leaves u64 | grid cells u64
//!        | row bytes u32 | padding | rows | nodes | leaves | depths | grid
//! ```
//!
//! `rows` is the vertex cache as it is held in memory on a little-endian machine: per vertex 81
//! `u16` ([`Stored`]), starting at a multiple of 64 bytes from the start of the file (the
//! padding, zeros, puts it there), so the file can be mapped and its rows read in place. Then
//! the tree ([`TreeTables`]): nodes as `u32`, leaves as 8 `u32` corners, depths as `u8`, the
//! grid table as `u32`. All little-endian.
//!
//! The tables are a function of the other sections and of the code that builds them, so they
//! are used only when `build` is [`BUILD`] and the tree is the `TREE` section's node by node
//! ([`Octree::from_tables`]); otherwise loading builds them as without the section. Like every
//! section it is inside the payload's CRC-32.

use super::super::memory::zeroed_rows;
use super::super::row::Stored;
use super::super::vertex_cache::VertexCache;
use super::bytes::{put_u32, put_u64, Reader};
use crate::model::types::ModelError;
use crate::tree::{Leaf, Octree, TreeTables};
use memmap2::Mmap;
use std::sync::Arc;
use uplift_spectral::spectrum::N_SAMPLES;

/// The section's tag.
pub(super) const TAG: &[u8; 4] = b"TABL";

/// The version of what loading builds: raise it with any change to the spectra
/// [`build::vertex_spectra`](super::super::build) gives, or to the tree's numbering
/// ([`Octree::cluster`]), for the same stored data, so that files written before the change
/// are built again rather than answered from stale tables.
pub(in crate::model) const BUILD: u32 = 1;

/// Where the rows start: a multiple of this many bytes from the start of the file.
const ALIGN: usize = 64;

/// Bytes of a stored row.
const ROW_BYTES: usize = std::mem::size_of::<Stored>();

/// What a file holds that loading would otherwise build: its `TABL` section, and a direct
/// field's `DFLD` (its body, of this build).
#[derive(Default)]
pub(in crate::model) struct Prebuilt<'a> {
    /// The tree's tables and the vertex cache.
    pub tables: Option<StoredTables<'a>>,
    /// A direct field's stored form ([`crate::model::direct`]), after its build number.
    pub direct: Option<&'a [u8]>,
    /// The file, when it is mapped: the vertex cache is then read in place.
    pub map: Option<&'a Arc<Mmap>>,
}

/// A `TABL` section as read, not yet checked against the model's tree.
pub(in crate::model) struct StoredTables<'a> {
    build: u32,
    grid_depth: u32,
    vertices: usize,
    /// Where the rows start in the file.
    rows_at: usize,
    rows: &'a [u8],
    nodes: &'a [u8],
    leaves: &'a [u8],
    depths: &'a [u8],
    grid: &'a [u8],
}

impl StoredTables<'_> {
    /// The tree and the vertex cache, when they are of this build and the tree is the one
    /// `shape` describes; `None` otherwise. The rows are read in place when the file is `map`,
    /// else copied into a table advised for huge pages (as a built one).
    pub(in crate::model) fn take(
        &self,
        shape: &[u8],
        map: Option<&Arc<Mmap>>,
    ) -> Option<(Octree, VertexCache)> {
        if self.build != BUILD {
            return None;
        }
        let u32s = |b: &[u8]| -> Vec<u32> {
            b.chunks_exact(4)
                .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect()
        };
        let corners = u32s(self.leaves);
        let tables = TreeTables {
            nodes: u32s(self.nodes),
            leaves: corners
                .chunks_exact(8)
                .map(|c| Leaf {
                    corners: std::array::from_fn(|i| c[i]),
                })
                .collect(),
            depths: self.depths.to_vec(),
            grid: u32s(self.grid),
            grid_depth: self.grid_depth,
            vertices: self.vertices,
        };
        let tree = Octree::from_tables(tables, shape)?;
        if let Some(rows) =
            map.and_then(|m| VertexCache::mapped(m.clone(), self.rows_at, self.vertices))
        {
            return Some((tree, rows));
        }
        let mut rows = zeroed_rows::<N_SAMPLES>(self.vertices);
        // On a little-endian machine this is a copy (the compiler sees it so).
        for (v, b) in rows
            .as_flattened_mut()
            .iter_mut()
            .zip(self.rows.chunks_exact(2))
        {
            *v = u16::from_le_bytes([b[0], b[1]]);
        }
        Some((tree, VertexCache::built(rows)))
    }
}

/// Appends the section for a loaded model's `tree` and vertex cache `spectra` to `out`, a file
/// being written from its first byte.
pub(super) fn write(out: &mut Vec<u8>, tree: &Octree, spectra: &[Stored]) {
    let t = tree.tables();
    // tag, length, then the fields; the padding brings the rows to the alignment.
    let fields_end = out.len() + 4 + 8 + 4 + 4 + 8 * 4 + 4;
    let padding = fields_end.next_multiple_of(ALIGN) - fields_end;
    let body_len = 4
        + 4
        + 8 * 4
        + 4
        + padding
        + std::mem::size_of_val(spectra)
        + 4 * t.nodes.len()
        + 32 * t.leaves.len()
        + t.depths.len()
        + 4 * t.grid.len();
    out.reserve(12 + body_len);
    out.extend_from_slice(TAG);
    put_u64(out, body_len as u64);
    put_u32(out, BUILD);
    put_u32(out, t.grid_depth);
    for n in [t.vertices, t.nodes.len(), t.leaves.len(), t.grid.len()] {
        put_u64(out, n as u64);
    }
    put_u32(out, ROW_BYTES as u32);
    out.resize(out.len() + padding, 0);
    debug_assert_eq!(out.len() % ALIGN, 0);
    out.extend(spectra.as_flattened().iter().flat_map(|v| v.to_le_bytes()));
    out.extend(t.nodes.iter().flat_map(|v| v.to_le_bytes()));
    out.extend(
        t.leaves
            .iter()
            .flat_map(|l| l.corners)
            .flat_map(|v| v.to_le_bytes()),
    );
    out.extend_from_slice(&t.depths);
    out.extend(t.grid.iter().flat_map(|v| v.to_le_bytes()));
}

/// Reads a `TABL` section's body, which starts `at` bytes from the start of the file.
pub(super) fn read(body: &[u8], at: usize) -> Result<StoredTables<'_>, ModelError> {
    let bad = |m: String| ModelError::Inconsistent(format!("TABL: {m}"));
    let mut r = Reader::new(body);
    let build = r.u32()?;
    let grid_depth = r.u32()?;
    let mut count = || -> Result<usize, ModelError> {
        usize::try_from(r.u64()?).map_err(|_| bad("a count past the address space".into()))
    };
    let (vertices, nodes, leaves, grid) = (count()?, count()?, count()?, count()?);
    let row_bytes = r.u32()? as usize;
    if row_bytes != ROW_BYTES {
        return Err(bad(format!(
            "rows of {row_bytes} bytes; this build stores {ROW_BYTES}"
        )));
    }
    let fields_end = at + r.position();
    r.take(fields_end.next_multiple_of(ALIGN) - fields_end)?;
    let rows_at = at + r.position();
    let mut part = |n: usize, size: usize| match n.checked_mul(size) {
        Some(bytes) => r.take(bytes),
        None => Err(bad(format!("{n} entries"))),
    };
    let tables = StoredTables {
        build,
        grid_depth,
        vertices,
        rows_at,
        rows: part(vertices, ROW_BYTES)?,
        nodes: part(nodes, 4)?,
        leaves: part(leaves, 32)?,
        depths: part(leaves, 1)?,
        grid: part(grid, 4)?,
    };
    r.finish("TABL")?;
    Ok(tables)
}

#[cfg(test)]
mod tests {
    use super::super::super::{FileForm, Model};
    use super::super::bytes::Reader;
    use super::super::{section, HEADER};
    use super::*;
    use uplift_spectral::spectrum::N_SAMPLES;

    fn model() -> Model {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/model-v2-tcs-depth2.uplift"
        );
        Model::from_bytes(&std::fs::read(path).expect("the test model")).expect("loads")
    }

    /// `file` with its `TABL` section's body passed through `edit`, framed and checksummed anew.
    fn edited(file: &[u8], edit: impl Fn(&mut Vec<u8>)) -> Vec<u8> {
        let mut r = Reader::new(&file[HEADER..]);
        let mut payload = Vec::new();
        while !r.done() {
            let tag: [u8; 4] = r.array().expect("tag");
            let len = r.u64().expect("length") as usize;
            let mut body = r.take(len).expect("body").to_vec();
            if &tag == TAG {
                edit(&mut body);
            }
            section(&mut payload, &tag, &body);
        }
        let mut out = file[..12].to_vec();
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
        out.extend_from_slice(&payload);
        out
    }

    fn assert_same_answers(a: &Model, b: &Model) {
        let (mut s, mut t) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
        for i in 0..1000 {
            let rgb = [i % 10, (i / 10) % 10, i / 100].map(|v| v as f64 / 9.0);
            a.uplift(rgb, &mut s);
            b.uplift(rgb, &mut t);
            assert_eq!(s, t, "{rgb:?}");
        }
        for k in 0..a.constraints().len() as u32 {
            let rgb = a.constraint_rgb(k).expect("rgb").to_array();
            a.uplift(rgb, &mut s);
            b.uplift(rgb, &mut t);
            assert_eq!(s, t, "constraint {k}");
        }
    }

    #[test]
    fn a_file_with_its_tables_loads_them_and_answers_alike() {
        let m = model();
        assert!(!m.cache_from_file());
        let with = m.to_bytes_as(FileForm::WithCache).expect("bytes");
        let compact = m.to_bytes().expect("bytes");
        assert!(with.len() > compact.len() + m.spectra.len() * ROW_BYTES);
        assert!(!Model::from_bytes(&compact)
            .expect("loads")
            .cache_from_file());
        let back = Model::from_bytes(&with).expect("loads");
        assert!(back.cache_from_file());
        let (a, b) = (back.tree.tables(), m.tree.tables());
        assert!(a.nodes == b.nodes, "nodes");
        assert!(a.leaves == b.leaves, "leaves");
        assert!(a.depths == b.depths, "depths");
        assert!(a.grid == b.grid, "grid");
        assert_eq!((a.grid_depth, a.vertices), (b.grid_depth, b.vertices));
        assert!(back.spectra[..] == m.spectra[..]);
        assert!(!back.cache_mapped(), "bytes, not a map: copied");
        assert_same_answers(&m, &back);
        // Written again, the same bytes.
        assert!(back.to_bytes_as(FileForm::WithCache).expect("bytes") == with);
    }

    #[test]
    fn tables_of_another_build_or_tree_are_built_again() {
        let m = model();
        let with = m.to_bytes_as(FileForm::WithCache).expect("bytes");
        let other_build = edited(&with, |b| {
            b[..4].copy_from_slice(&(BUILD + 1).to_le_bytes())
        });
        // The root made a leaf: not the TREE section's tree.
        let t = m.tree.tables();
        let tail = 4 * t.nodes.len() + 33 * t.leaves.len() + 4 * t.grid.len();
        let other_tree = edited(&with, |b| {
            let root = b.len() - tail;
            b[root..root + 4].copy_from_slice(&(1u32 << 31).to_le_bytes());
        });
        for file in [other_build, other_tree] {
            let back = Model::from_bytes(&file).expect("loads");
            assert!(!back.cache_from_file());
            assert_same_answers(&m, &back);
        }
    }

    #[test]
    fn a_cut_or_inconsistent_section_is_an_error_not_a_panic() {
        let m = model();
        let with = m.to_bytes_as(FileForm::WithCache).expect("bytes");
        for keep in [0usize, 3, 20, 44, 100, 5000] {
            let file = edited(&with, |b| b.truncate(keep));
            assert!(Model::from_bytes(&file).is_err(), "kept {keep}");
        }
        let file = edited(&with, |b| b.push(0));
        assert!(Model::from_bytes(&file).is_err());
        let file = edited(&with, |b| {
            b[16..24].copy_from_slice(&u64::MAX.to_le_bytes())
        });
        assert!(Model::from_bytes(&file).is_err());
    }
}
