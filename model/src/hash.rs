//! A fast hash for maps keyed by packed integers (lattice points, cells, colours), where the
//! standard SipHash, built to resist chosen keys, costs 3–4× more and the keys are not chosen
//! by an adversary: a model's tree shape is checked and its points are lattice positions; a
//! texture's colours are bounded in number by its texels.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// A multiply–fold hash of integer keys.
#[derive(Default)]
pub struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    fn write_u8(&mut self, v: u8) {
        self.write_u64(v as u64);
    }
    fn write_u32(&mut self, v: u32) {
        self.write_u64(v as u64);
    }
    fn write_usize(&mut self, v: usize) {
        self.write_u64(v as u64);
    }
    fn write_u64(&mut self, v: u64) {
        // The folded 128-bit product: every input bit reaches the low bits the table indexes
        // with and the high bits it tags with (a plain multiply leaves the low bits of packed
        // lattice points to the low coordinate alone).
        let m = u128::from(self.0.rotate_left(5) ^ v) * 0x517c_c1b7_2722_0a95u128;
        self.0 = (m as u64) ^ ((m >> 64) as u64);
    }
    fn write_u128(&mut self, v: u128) {
        self.write_u64(v as u64);
        self.write_u64((v >> 64) as u64);
    }
    fn finish(&self) -> u64 {
        self.0
    }
}

/// A `HashMap` with [`KeyHasher`].
pub type KeyMap<K, V> = HashMap<K, V, BuildHasherDefault<KeyHasher>>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_map_to_their_values() {
        let mut m: KeyMap<u64, u32> = KeyMap::default();
        for i in 0..10_000u64 {
            m.insert(i * 0x1_0000_0001, i as u32);
        }
        assert_eq!(m.len(), 10_000);
        assert!((0..10_000u64).all(|i| m[&(i * 0x1_0000_0001)] == i as u32));
        let mut w: KeyMap<u128, u8> = KeyMap::default();
        w.insert(1 << 100, 1);
        w.insert(1, 2);
        assert_eq!((w[&(1 << 100)], w[&1]), (1, 2));
    }
}
