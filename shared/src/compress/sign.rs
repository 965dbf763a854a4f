//! Scaled sign: `C(x) = ‖x‖₁ / d · sign(x)`.
//!
//! Format v1: the scale `‖x‖₁ / d` as one float, then one bit per
//! coordinate, 1 for negative; zero counts as positive (its value is then
//! still exact for `x = 0`, and the contraction bound holds either way).
//! `(r, φ) = (1, 1/d)`: `‖C(x) − x‖² = ‖x‖² − ‖x‖₁²/d ≤ (1 − 1/d)‖x‖²`.

use super::bits::{BitReader, BitWriter, packed_len};
use super::{
    CodecId, Compressor, Contraction, DecodeError, EncodeError, NOMINAL_FLOAT_BITS, WireFloat,
    check_decode_args, check_encode_args,
};
use crate::rng::Rng;

/// The scaled sign compressor.
#[derive(Debug, Clone)]
pub struct ScaledSign {
    d: usize,
    wire: WireFloat,
}

impl ScaledSign {
    /// Scaled sign on `R^d`.
    pub fn new(d: usize, wire: WireFloat) -> Self {
        Self { d, wire }
    }
}

impl Compressor for ScaledSign {
    fn id(&self) -> CodecId {
        CodecId::Sign
    }
    fn dim(&self) -> usize {
        self.d
    }
    fn wire_float(&self) -> WireFloat {
        self.wire
    }
    fn payload_len(&self) -> usize {
        self.wire.width() + packed_len(self.d, 1)
    }
    fn nominal_bits(&self) -> u64 {
        NOMINAL_FLOAT_BITS + self.d as u64
    }
    fn contraction(&self) -> Contraction {
        Contraction {
            r: 1.0,
            phi: 1.0 / self.d as f64,
        }
    }

    fn encode(&mut self, x: &[f64], _rng: &mut Rng, out: &mut [u8]) -> Result<(), EncodeError> {
        check_encode_args(self, x, out)?;
        let scale = x.iter().map(|v| v.abs()).sum::<f64>() / self.d as f64;
        let (head, packed) = out.split_at_mut(self.wire.width());
        if !self.wire.write(scale, head) {
            let coordinate = x.iter().position(|v| !v.is_finite()).unwrap_or(0);
            return Err(EncodeError::NonFinite { coordinate });
        }
        let mut bw = BitWriter::new(packed);
        for &v in x {
            bw.put((v < 0.0) as u32, 1);
        }
        bw.finish();
        Ok(())
    }

    fn decode(&self, bytes: &[u8], out: &mut [f64]) -> Result<(), DecodeError> {
        check_decode_args(self, bytes, out)?;
        let (head, packed) = bytes.split_at(self.wire.width());
        let scale = self.wire.read(head);
        if !scale.is_finite() {
            return Err(DecodeError::NonFinite { position: 0 });
        }
        if scale < 0.0 {
            return Err(DecodeError::NegativeScale(scale));
        }
        let mut br = BitReader::new(packed);
        for o in out.iter_mut() {
            *o = if br.get(1) == 1 { -scale } else { scale };
        }
        if !br.rest_is_zero() {
            out.fill(0.0);
            return Err(DecodeError::NonZeroPadding);
        }
        Ok(())
    }
}
