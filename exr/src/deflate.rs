//! A fast zlib (RFC 1950) stream of literal-only deflate (RFC 1951) blocks, each with its own
//! Huffman code: what OpenEXR's ZIP predictor leaves for noisy half floats (the low bytes near
//! random, the high bytes small differences) gets almost nothing from LZ77 matches, so they are
//! not searched for. About 1.5 ns a byte, histogram and checksum included (650 MB/s on one core
//! for a real 11 MB spectral block; `zip_block`'s `zip_throughput` bench), against 10–30 for a
//! zlib at levels 1–4, for a stream 2–4 % larger than level 4's on noisy spectral textures. Any
//! inflater decodes it.

use simd_adler32::Adler32;

/// Bytes per deflate block (each gets a Huffman code fitted to its bytes).
pub(crate) const BLOCK: usize = 64 << 10;

/// Longest literal/length code (RFC 1951).
const MAX_BITS: u32 = 15;

/// Longest code-length code (RFC 1951).
const MAX_CL_BITS: u32 = 7;

/// The order in which the code-length code lengths are sent (RFC 1951, 3.2.7).
const CL_ORDER: [usize; 19] = [
    16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15,
];

/// `data` as a zlib stream, appended to `out` (the tests' and benches' entry point; the
/// encoder feeds [`ZlibLiterals`] a block at a time).
#[cfg(test)]
pub(crate) fn zlib_literals(data: &[u8], out: &mut Vec<u8>) {
    out.reserve(data.len() + data.len() / 64 + 64);
    let mut z = ZlibLiterals::new(out);
    let mut blocks = data.chunks(BLOCK).peekable();
    if blocks.peek().is_none() {
        z.block(&[], true);
    }
    while let Some(block) = blocks.next() {
        z.block(block, blocks.peek().is_none());
    }
    z.finish();
}

/// A zlib stream written a deflate block at a time, for callers that produce the data in
/// pieces (at most [`BLOCK`] bytes each keeps the codes fitted to the data).
pub(crate) struct ZlibLiterals<'a> {
    w: BitWriter<'a>,
    /// The checksum of the data so far.
    adler: Adler32,
}

impl<'a> ZlibLiterals<'a> {
    /// Starts a stream at the end of `out`.
    pub(crate) fn new(out: &'a mut Vec<u8>) -> Self {
        // CMF: deflate, 32 KiB window; FLG: fastest, no dictionary, check bits.
        out.extend_from_slice(&[0x78, 0x01]);
        ZlibLiterals {
            w: BitWriter { out, bits: 0, n: 0 },
            adler: Adler32::new(),
        }
    }

    /// Appends `data` as one dynamic-Huffman block, the stream's final one if `last`.
    pub(crate) fn block(&mut self, data: &[u8], last: bool) {
        self.adler.write(data);
        literal_block(&mut self.w, data, last);
    }

    /// Ends the stream (after the block marked `last`) with its checksum.
    pub(crate) fn finish(mut self) {
        self.w.flush();
        let adler = self.adler.finish();
        self.w.out.extend_from_slice(&adler.to_be_bytes());
    }
}

/// Least significant bit first, as deflate packs them. Between calls fewer than 8 bits are
/// pending.
struct BitWriter<'a> {
    out: &'a mut Vec<u8>,
    bits: u64,
    n: u32,
}

impl BitWriter<'_> {
    /// Appends the `len` low bits of `v` (`len` ≤ 32), bytewise: for headers.
    fn put(&mut self, v: u32, len: u32) {
        self.bits |= (v as u64) << self.n;
        self.n += len;
        while self.n >= 8 {
            self.out.push(self.bits as u8);
            self.bits >>= 8;
            self.n -= 8;
        }
    }

    /// Appends the codes of `data`'s bytes (`table`: code and length per byte, lengths at most
    /// [`MAX_BITS`]), `total` bits in all. The output is sized first, then written with
    /// 8-byte stores, each after [`PER_STORE`] codes.
    fn put_literals(&mut self, data: &[u8], table: &[(u32, u32); 256], total: u64) {
        let start = self.out.len();
        // The whole bytes, and 8 bytes of room for the last store.
        let size = (self.n as u64 + total) / 8 + 8;
        self.out.resize(start + size as usize, 0);
        let buf = &mut self.out[start..];
        let (mut pos, mut bits, mut n) = (0usize, self.bits, self.n);
        let mut groups = data.chunks_exact(PER_STORE);
        for g in &mut groups {
            // The codes of the group, joined (at most 7 + PER_STORE × MAX_BITS < 64 bits).
            let (mut codes, mut len) = (0u64, 0u32);
            for &b in g {
                let (c, l) = table[b as usize];
                codes |= (c as u64) << len;
                len += l;
            }
            bits |= codes << n;
            n += len;
            buf[pos..pos + 8].copy_from_slice(&bits.to_le_bytes());
            pos += (n / 8) as usize;
            bits >>= n & !7;
            n &= 7;
        }
        for &b in groups.remainder() {
            let (c, l) = table[b as usize];
            bits |= (c as u64) << n;
            n += l;
            buf[pos..pos + 8].copy_from_slice(&bits.to_le_bytes());
            pos += (n / 8) as usize;
            bits >>= n & !7;
            n &= 7;
        }
        self.out.truncate(start + pos);
        (self.bits, self.n) = (bits, n);
    }

    /// Writes the pending bits, padded to a byte.
    fn flush(&mut self) {
        if self.n > 0 {
            self.out.push(self.bits as u8);
        }
        (self.bits, self.n) = (0, 0);
    }
}

/// Literal codes per 8-byte store: with fewer than 8 bits pending, they must fit in 57 bits.
const PER_STORE: usize = (57 / MAX_BITS) as usize;

/// One dynamic-Huffman block holding `data` as literals.
fn literal_block(w: &mut BitWriter, data: &[u8], last: bool) {
    // Symbol frequencies, in four tables to keep increments independent.
    let mut f4 = [[0u32; 256]; 4];
    let mut quads = data.chunks_exact(4);
    for q in &mut quads {
        f4[0][q[0] as usize] += 1;
        f4[1][q[1] as usize] += 1;
        f4[2][q[2] as usize] += 1;
        f4[3][q[3] as usize] += 1;
    }
    for &b in quads.remainder() {
        f4[0][b as usize] += 1;
    }
    let mut freq = [0u32; 257];
    for (s, f) in freq.iter_mut().take(256).enumerate() {
        *f = f4[0][s] + f4[1][s] + f4[2][s] + f4[3][s];
    }
    freq[256] = 1; // end of block
    let mut lit_len = [0u8; 257];
    code_lengths(&freq, MAX_BITS, &mut lit_len);
    let lit_code = canonical_codes(&lit_len);
    // Two distance codes of one bit (a complete code; never used).
    let mut lengths = [0u8; 259];
    lengths[..257].copy_from_slice(&lit_len);
    lengths[257] = 1;
    lengths[258] = 1;

    // The code lengths, runs of zeros run-length coded: (symbol, extra bits, extra length).
    let mut runs: Vec<(u8, u32, u32)> = Vec::with_capacity(259);
    let mut i = 0;
    while i < lengths.len() {
        let l = lengths[i];
        // Only zeros are counted (counting every run from each of its lengths is quadratic:
        // near-uniform bytes give 256 equal lengths).
        let run = match l {
            0 => lengths[i..].iter().take_while(|&&x| x == 0).count(),
            _ => 1,
        };
        if l == 0 && run >= 11 {
            let r = run.min(138);
            runs.push((18, r as u32 - 11, 7));
            i += r;
        } else if l == 0 && run >= 3 {
            let r = run.min(10);
            runs.push((17, r as u32 - 3, 3));
            i += r;
        } else {
            runs.push((l, 0, 0));
            i += 1;
        }
    }
    let mut cl_freq = [0u32; 19];
    for &(s, _, _) in &runs {
        cl_freq[s as usize] += 1;
    }
    let mut cl_len = [0u8; 19];
    code_lengths(&cl_freq, MAX_CL_BITS, &mut cl_len);
    let cl_code = canonical_codes(&cl_len);
    let hclen = CL_ORDER
        .iter()
        .rposition(|&s| cl_len[s] != 0)
        .map_or(4, |p| (p + 1).max(4));

    w.put(last as u32, 1);
    w.put(2, 2); // dynamic Huffman codes
    w.put(0, 5); // HLIT: 257 literal/length codes
    w.put(1, 5); // HDIST: 2 distance codes
    w.put(hclen as u32 - 4, 4);
    for &s in &CL_ORDER[..hclen] {
        w.put(cl_len[s] as u32, 3);
    }
    for &(s, extra, extra_len) in &runs {
        w.put(cl_code[s as usize], cl_len[s as usize] as u32);
        if extra_len > 0 {
            w.put(extra, extra_len);
        }
    }
    let table: [(u32, u32); 256] = std::array::from_fn(|s| (lit_code[s], lit_len[s] as u32));
    let total: u64 = (0..256).map(|s| freq[s] as u64 * lit_len[s] as u64).sum();
    w.put_literals(data, &table, total);
    w.put(lit_code[256], lit_len[256] as u32);
}

/// Huffman code lengths (at most `max_bits`) for the symbols' frequencies; unused symbols get 0.
/// At least two symbols get a code, so that the code is complete.
fn code_lengths(freq: &[u32], max_bits: u32, lengths: &mut [u8]) {
    let mut f: Vec<u64> = freq.iter().map(|&x| x as u64).collect();
    let used = f.iter().filter(|&&x| x > 0).count();
    if used < 2 {
        for x in f.iter_mut().filter(|x| **x == 0).take(2 - used) {
            *x = 1;
        }
    }
    loop {
        lengths.iter_mut().for_each(|l| *l = 0);
        // Frequency and symbol in one integer: sorting integers is several times faster.
        let mut leaves: Vec<u64> = f
            .iter()
            .enumerate()
            .filter(|(_, &x)| x > 0)
            .map(|(s, &x)| (x << 16) | s as u64)
            .collect();
        leaves.sort_unstable();
        // Two-queue Huffman: leaves in order, then internal nodes in order of creation.
        let n = leaves.len();
        let mut weight: Vec<u64> = leaves.iter().map(|l| l >> 16).collect();
        let mut parent = vec![0usize; 2 * n - 1];
        let (mut next_leaf, mut next_node) = (0usize, n);
        for _ in 0..n - 1 {
            let mut take = |weight: &Vec<u64>| {
                let leaf_first = next_leaf < n
                    && (next_node >= weight.len() || weight[next_leaf] <= weight[next_node]);
                if leaf_first {
                    next_leaf += 1;
                    next_leaf - 1
                } else {
                    next_node += 1;
                    next_node - 1
                }
            };
            let a = take(&weight);
            let b = take(&weight);
            let id = weight.len();
            weight.push(weight[a] + weight[b]);
            parent[a] = id;
            parent[b] = id;
        }
        // Depths from the root (the last node) down: a parent comes after its children.
        let mut depth = vec![0u32; 2 * n - 1];
        for i in (0..2 * n - 2).rev() {
            depth[i] = depth[parent[i]] + 1;
        }
        if depth[..n].iter().all(|&d| d <= max_bits) {
            for (&l, &d) in leaves.iter().zip(&depth[..n]) {
                lengths[(l & 0xffff) as usize] = d as u8;
            }
            return;
        }
        // Too deep: flatten the frequencies and try again.
        for x in f.iter_mut().filter(|x| **x > 0) {
            *x = (*x >> 1) | 1;
        }
    }
}

/// Canonical Huffman codes for the code lengths (RFC 1951, 3.2.2), bit-reversed for writing
/// least significant bit first.
fn canonical_codes(lengths: &[u8]) -> Vec<u32> {
    let mut count = [0u32; 16];
    for &l in lengths {
        count[l as usize] += 1;
    }
    count[0] = 0;
    let mut next = [0u32; 16];
    let mut code = 0u32;
    for bits in 1..16 {
        code = (code + count[bits - 1]) << 1;
        next[bits] = code;
    }
    lengths
        .iter()
        .map(|&l| {
            if l == 0 {
                return 0;
            }
            let c = next[l as usize];
            next[l as usize] += 1;
            c.reverse_bits() >> (32 - l as u32)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inflate(z: &[u8]) -> Vec<u8> {
        miniz_oxide::inflate::decompress_to_vec_zlib(z).expect("a valid zlib stream")
    }

    #[test]
    fn streams_inflate_to_their_data() {
        let skewed: Vec<u8> = crate::test_data::noise_bytes(7, 300_000)
            .iter()
            .map(|&r| 128u8.wrapping_add((r % 7).wrapping_sub(3)))
            .collect();
        // Fibonacci frequencies force a code deeper than 15 bits before flattening.
        let mut fib = vec![];
        let (mut x, mut y) = (1usize, 1usize);
        for s in 0..25u8 {
            fib.extend(std::iter::repeat_n(s, x));
            (x, y) = (y, x + y);
        }
        let cases: Vec<Vec<u8>> = vec![
            vec![],
            vec![42],
            vec![7; 100_000],
            (0..=255).collect(),
            crate::test_data::noise_bytes(3, 200_001),
            skewed.clone(),
            fib,
        ];
        for data in &cases {
            let mut z = vec![];
            zlib_literals(data, &mut z);
            assert_eq!(inflate(&z), *data, "{} bytes", data.len());
        }
        let mut z = vec![];
        zlib_literals(&skewed, &mut z);
        assert!(z.len() < skewed.len() / 2, "{} bytes", z.len());
    }

    #[test]
    fn code_lengths_stay_within_the_limit() {
        let freq: Vec<u32> = (0..30).map(|i| 1u32 << i.min(29)).collect();
        let mut len = vec![0u8; 30];
        code_lengths(&freq, 15, &mut len);
        assert!(len.iter().all(|&l| (1..=15).contains(&l)));
        // Kraft: a complete code.
        let kraft: f64 = len.iter().map(|&l| 0.5f64.powi(l as i32)).sum();
        assert!((kraft - 1.0).abs() < 1e-12, "{kraft}");
        let mut one = [0u8; 3];
        code_lengths(&[0, 5, 0], 7, &mut one);
        assert_eq!(one.iter().filter(|&&l| l == 1).count(), 2);
    }

    /// The Adler-32 checksum of `data`, computed as RFC 1950 defines it.
    fn adler32_reference(data: &[u8]) -> u32 {
        let (mut a, mut b) = (1u32, 0u32);
        for &x in data {
            a = (a + x as u32) % 65521;
            b = (b + a) % 65521;
        }
        (b << 16) | a
    }

    #[test]
    fn adler32_matches_the_reference() {
        let adler = |pieces: &[&[u8]]| {
            let mut h = Adler32::new();
            pieces.iter().for_each(|p| h.write(p));
            h.finish()
        };
        assert_eq!(adler(&[b"Wikipedia"]), 0x11E6_0398);
        assert_eq!(adler(&[]), 1);
        let noise = crate::test_data::noise_bytes(5, 200_003);
        let ones = vec![255u8; 100_000];
        for len in [
            0, 1, 15, 16, 17, 63, 5551, 5552, 5553, 11_104, 65_537, 200_003,
        ] {
            for data in [&noise[..len], &ones[..len.min(ones.len())]] {
                assert_eq!(adler(&[data]), adler32_reference(data), "{len} bytes");
                // In pieces, as the stream feeds it.
                let (p, q) = data.split_at(len / 3);
                assert_eq!(adler(&[p, q]), adler32_reference(data), "{len} bytes");
            }
        }
    }
}
