//! Little-endian writes and checked reads of a model file's sections, shared by its sections'
//! readers and writers.

use crate::model::types::ModelError;

pub(in crate::model) fn put_u32(w: &mut Vec<u8>, v: u32) {
    w.extend_from_slice(&v.to_le_bytes());
}
pub(in crate::model) fn put_u64(w: &mut Vec<u8>, v: u64) {
    w.extend_from_slice(&v.to_le_bytes());
}
pub(in crate::model) fn put_f64(w: &mut Vec<u8>, v: f64) {
    w.extend_from_slice(&v.to_le_bytes());
}
pub(in crate::model) fn put_str(w: &mut Vec<u8>, s: &str) {
    put_u32(w, s.len() as u32);
    w.extend_from_slice(s.as_bytes());
}

/// Little-endian reads from a section, each failing with [`ModelError::Truncated`] at the end.
pub(in crate::model) struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    pub(in crate::model) fn new(bytes: &'a [u8]) -> Self {
        Reader { bytes, at: 0 }
    }
    /// Bytes read so far.
    pub(in crate::model) fn position(&self) -> usize {
        self.at
    }
    pub(in crate::model) fn done(&self) -> bool {
        self.at >= self.bytes.len()
    }
    pub(in crate::model) fn take(&mut self, n: usize) -> Result<&'a [u8], ModelError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or_else(|| {
            ModelError::Truncated(format!("{n} bytes wanted at offset {}", self.at))
        })?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    pub(in crate::model) fn array<const N: usize>(&mut self) -> Result<[u8; N], ModelError> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }
    pub(in crate::model) fn u8(&mut self) -> Result<u8, ModelError> {
        Ok(self.array::<1>()?[0])
    }
    pub(in crate::model) fn u32(&mut self) -> Result<u32, ModelError> {
        Ok(u32::from_le_bytes(self.array()?))
    }
    pub(in crate::model) fn u64(&mut self) -> Result<u64, ModelError> {
        Ok(u64::from_le_bytes(self.array()?))
    }
    pub(in crate::model) fn f32(&mut self) -> Result<f32, ModelError> {
        Ok(f32::from_le_bytes(self.array()?))
    }
    pub(in crate::model) fn f64(&mut self) -> Result<f64, ModelError> {
        Ok(f64::from_le_bytes(self.array()?))
    }
    /// A `u32` count of items of at least `min_bytes` each, checked against what is left.
    pub(in crate::model) fn count(&mut self, min_bytes: usize) -> Result<usize, ModelError> {
        let n = self.u32()? as usize;
        if n.saturating_mul(min_bytes) > self.bytes.len() - self.at {
            return Err(ModelError::Truncated(format!("{n} items announced")));
        }
        Ok(n)
    }
    /// A `u64` count of items of at least `min_bytes` each, checked against what is left.
    pub(in crate::model) fn count_u64(&mut self, min_bytes: usize) -> Result<usize, ModelError> {
        let n = self.u64()?;
        match usize::try_from(n) {
            Ok(n) if n.saturating_mul(min_bytes) <= self.bytes.len() - self.at => Ok(n),
            _ => Err(ModelError::Truncated(format!("{n} items announced"))),
        }
    }
    pub(in crate::model) fn str(&mut self) -> Result<String, ModelError> {
        let n = self.count(1)?;
        String::from_utf8(self.take(n)?.to_vec())
            .map_err(|_| ModelError::Inconsistent("a string is not UTF-8".into()))
    }
    /// Checks the section was read to its end.
    pub(in crate::model) fn finish(&self, name: &str) -> Result<(), ModelError> {
        if self.done() {
            Ok(())
        } else {
            Err(ModelError::Inconsistent(format!(
                "{} bytes left over in the {name} section",
                self.bytes.len() - self.at
            )))
        }
    }
}
