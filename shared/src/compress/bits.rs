//! Little-endian bit packing of fixed-width codes.
//!
//! Code `i` of width `w` occupies bits `i*w .. (i+1)*w` of the stream, bit 0
//! being the least significant bit of byte 0. Unused bits of the last byte
//! are zero, and readers reject them otherwise.

/// Bytes needed for `count` codes of `width` bits.
pub const fn packed_len(count: usize, width: u32) -> usize {
    (count * width as usize).div_ceil(8)
}

/// Writes codes into a byte slice of exactly [`packed_len`] bytes.
#[derive(Debug)]
pub struct BitWriter<'a> {
    out: &'a mut [u8],
    pos: usize,
    acc: u64,
    nbits: u32,
}

impl<'a> BitWriter<'a> {
    /// A writer at the start of `out`.
    pub fn new(out: &'a mut [u8]) -> Self {
        Self {
            out,
            pos: 0,
            acc: 0,
            nbits: 0,
        }
    }

    /// Appends the low `width` bits of `code` (`width <= 32`).
    #[inline(always)]
    pub fn put(&mut self, code: u32, width: u32) {
        debug_assert!(width <= 32 && (width == 32 || code >> width == 0));
        self.acc |= (code as u64) << self.nbits;
        self.nbits += width;
        if self.nbits >= 32 {
            let bytes = (self.acc as u32).to_le_bytes();
            let end = (self.pos + 4).min(self.out.len());
            self.out[self.pos..end].copy_from_slice(&bytes[..end - self.pos]);
            self.pos = end;
            self.acc >>= 32;
            self.nbits -= 32;
        }
    }

    /// Flushes the partial last byte(s), zero-padded.
    pub fn finish(mut self) {
        while self.nbits > 0 {
            if self.pos < self.out.len() {
                self.out[self.pos] = self.acc as u8;
            }
            self.pos += 1;
            self.acc >>= 8;
            self.nbits = self.nbits.saturating_sub(8);
        }
    }
}

/// Reads codes back; see [`BitWriter`].
#[derive(Debug)]
pub struct BitReader<'a> {
    bytes: &'a [u8],
    pos: usize,
    acc: u64,
    nbits: u32,
}

impl<'a> BitReader<'a> {
    /// A reader at the start of `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        Self {
            bytes,
            pos: 0,
            acc: 0,
            nbits: 0,
        }
    }

    /// Next code of `width` bits (`width <= 32`). Past the end it reads
    /// zeros; callers size the input with [`packed_len`] first.
    #[inline(always)]
    pub fn get(&mut self, width: u32) -> u32 {
        if self.nbits < width {
            let mut word = [0u8; 4];
            let end = (self.pos + 4).min(self.bytes.len());
            let n = end.saturating_sub(self.pos);
            word[..n].copy_from_slice(&self.bytes[self.pos..end]);
            self.pos = end;
            self.acc |= (u32::from_le_bytes(word) as u64) << self.nbits;
            self.nbits += 32;
        }
        let mask = if width == 32 {
            u32::MAX as u64
        } else {
            (1u64 << width) - 1
        };
        let code = (self.acc & mask) as u32;
        self.acc >>= width;
        self.nbits -= width;
        code
    }

    /// Whether every bit after the codes read so far is zero.
    pub fn rest_is_zero(&self) -> bool {
        self.acc == 0
            && self.bytes[self.pos.min(self.bytes.len())..]
                .iter()
                .all(|&b| b == 0)
    }
}

/// `ceil(log2(n))` for `n >= 1`: bits per index into `0..n`.
pub const fn index_bits(n: usize) -> u32 {
    if n <= 1 {
        0
    } else {
        usize::BITS - (n - 1).leading_zeros()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn index_bits_is_ceil_log2() {
        assert_eq!(index_bits(1), 0);
        assert_eq!(index_bits(2), 1);
        assert_eq!(index_bits(10), 4);
        assert_eq!(index_bits(16), 4);
        assert_eq!(index_bits(17), 5);
        assert_eq!(index_bits(1_000_000), 20);
    }

    proptest! {
        #[test]
        fn pack_round_trip(width in 1u32..=32, raw in proptest::collection::vec(any::<u32>(), 0..200)) {
            let codes: Vec<u32> = raw.iter().map(|c| if width == 32 { *c } else { c & ((1 << width) - 1) }).collect();
            let mut buf = vec![0u8; packed_len(codes.len(), width)];
            let mut w = BitWriter::new(&mut buf);
            for &c in &codes { w.put(c, width); }
            w.finish();
            let mut r = BitReader::new(&buf);
            for &c in &codes { prop_assert_eq!(r.get(width), c); }
            prop_assert!(r.rest_is_zero());
        }
    }
}
