//! Identity: the vector itself.
//!
//! Format v1: `d` floats in coordinate order.

use super::{
    CodecId, Compressor, Contraction, DecodeError, EncodeError, NOMINAL_FLOAT_BITS, WireFloat,
    check_decode_args, check_encode_args,
};
use crate::rng::Rng;

/// `C(x) = x`; `(r, φ) = (1, 1)`.
#[derive(Debug, Clone)]
pub struct Identity {
    d: usize,
    wire: WireFloat,
}

impl Identity {
    /// Identity on `R^d`.
    pub fn new(d: usize, wire: WireFloat) -> Self {
        Self { d, wire }
    }
}

impl Compressor for Identity {
    fn id(&self) -> CodecId {
        CodecId::Identity
    }
    fn dim(&self) -> usize {
        self.d
    }
    fn wire_float(&self) -> WireFloat {
        self.wire
    }
    fn payload_len(&self) -> usize {
        self.d * self.wire.width()
    }
    fn nominal_bits(&self) -> u64 {
        self.d as u64 * NOMINAL_FLOAT_BITS
    }
    fn contraction(&self) -> Contraction {
        Contraction { r: 1.0, phi: 1.0 }
    }

    fn encode(&mut self, x: &[f64], _rng: &mut Rng, out: &mut [u8]) -> Result<(), EncodeError> {
        check_encode_args(self, x, out)?;
        let w = self.wire.width();
        let mut finite = true;
        match self.wire {
            // Written as tight loops over chunks so the compiler vectorizes them.
            WireFloat::F32 => {
                for (v, o) in x.iter().zip(out.chunks_exact_mut(4)) {
                    let f = *v as f32;
                    finite &= f.is_finite();
                    o.copy_from_slice(&f.to_le_bytes());
                }
            }
            WireFloat::F64 => {
                for (v, o) in x.iter().zip(out.chunks_exact_mut(8)) {
                    finite &= v.is_finite();
                    o.copy_from_slice(&v.to_le_bytes());
                }
            }
        }
        if !finite {
            let coordinate = (0..self.d)
                .find(|&i| !self.wire.read(&out[i * w..]).is_finite())
                .unwrap_or(0);
            return Err(EncodeError::NonFinite { coordinate });
        }
        Ok(())
    }

    fn decode(&self, bytes: &[u8], out: &mut [f64]) -> Result<(), DecodeError> {
        check_decode_args(self, bytes, out)?;
        let mut finite = true;
        match self.wire {
            WireFloat::F32 => {
                for (b, o) in bytes.chunks_exact(4).zip(out.iter_mut()) {
                    let f = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                    finite &= f.is_finite();
                    *o = f as f64;
                }
            }
            WireFloat::F64 => {
                for (b, o) in bytes.chunks_exact(8).zip(out.iter_mut()) {
                    let mut a = [0u8; 8];
                    a.copy_from_slice(b);
                    let f = f64::from_le_bytes(a);
                    finite &= f.is_finite();
                    *o = f;
                }
            }
        }
        if !finite {
            let position = out.iter().position(|v| !v.is_finite()).unwrap_or(0);
            out.fill(0.0);
            return Err(DecodeError::NonFinite { position });
        }
        Ok(())
    }
}
