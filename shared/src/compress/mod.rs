//! Compressors and their byte formats.
//!
//! Every compressor implements [`Compressor`]: it encodes a vector straight
//! into a caller's byte slice (which may be shared memory) and decodes bytes
//! back into a dense vector. Decoding validates every byte and returns a
//! [`DecodeError`], never panics. The formats are documented per module and
//! in `docs/wire-format.md`; [`FORMAT_VERSION`] versions them all.

pub mod bits;
mod identity;
mod quantize;
mod sign;
mod sparse;

pub use identity::Identity;
pub use quantize::Quantizer;
pub use sign::ScaledSign;
pub use sparse::{RandK, TopK};

use crate::rng::Rng;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Version of every payload format below. Bumped on any change.
pub const FORMAT_VERSION: u16 = 1;

/// Bits the paper counts per transmitted float, whatever the wire carries.
pub const NOMINAL_FLOAT_BITS: u64 = 32;

/// How floats travel on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WireFloat {
    /// IEEE 754 binary32, little endian (the default).
    #[default]
    F32,
    /// IEEE 754 binary64, little endian.
    F64,
}

impl WireFloat {
    /// Bytes per float.
    pub const fn width(self) -> usize {
        match self {
            WireFloat::F32 => 4,
            WireFloat::F64 => 8,
        }
    }

    /// Writes `v` at the start of `out`; `false` if the written value is not
    /// finite (an f64 beyond f32's range becomes infinite).
    #[inline(always)]
    pub fn write(self, v: f64, out: &mut [u8]) -> bool {
        match self {
            WireFloat::F32 => {
                let f = v as f32;
                out[..4].copy_from_slice(&f.to_le_bytes());
                f.is_finite()
            }
            WireFloat::F64 => {
                out[..8].copy_from_slice(&v.to_le_bytes());
                v.is_finite()
            }
        }
    }

    /// Reads the float at the start of `bytes` (which holds at least
    /// [`WireFloat::width`] bytes).
    #[inline(always)]
    pub fn read(self, bytes: &[u8]) -> f64 {
        match self {
            WireFloat::F32 => f32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as f64,
            WireFloat::F64 => {
                let mut b = [0u8; 8];
                b.copy_from_slice(&bytes[..8]);
                f64::from_le_bytes(b)
            }
        }
    }
}

/// Identifies a payload format in the message header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u16)]
pub enum CodecId {
    /// [`Identity`].
    Identity = 1,
    /// [`TopK`].
    TopK = 2,
    /// [`RandK`].
    RandK = 3,
    /// [`Quantizer`] as the paper's biased b-bit C2.
    BBit = 4,
    /// [`Quantizer`] as unbiased QSGD.
    Qsgd = 5,
    /// [`ScaledSign`].
    Sign = 6,
}

impl CodecId {
    /// The id of a header field value, if it names a codec.
    pub fn from_u16(v: u16) -> Option<Self> {
        Some(match v {
            1 => Self::Identity,
            2 => Self::TopK,
            3 => Self::RandK,
            4 => Self::BBit,
            5 => Self::Qsgd,
            6 => Self::Sign,
            _ => return None,
        })
    }
}

/// The constants `(r, φ)` of the paper's Assumption 6:
/// `E‖C(x)/r − x‖² ≤ (1 − φ)‖x‖²`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Contraction {
    /// Scaling `r > 0`.
    pub r: f64,
    /// Contraction `φ ∈ (0, 1]`.
    pub phi: f64,
}

/// Why bytes could not be decoded. Every variant means the bytes were not
/// used.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DecodeError {
    /// The payload does not have the format's exact length.
    #[error("payload is {got} bytes, the format needs {expected}")]
    Length { expected: usize, got: usize },
    /// A transmitted float is NaN or infinite.
    #[error("value {position} is not finite")]
    NonFinite { position: usize },
    /// A scale (norm) that must be non-negative is negative.
    #[error("scale is negative: {0}")]
    NegativeScale(f64),
    /// A sparse index is `>= d`.
    #[error("index {index} at position {position} is out of range 0..{dim}")]
    IndexOutOfRange {
        index: u32,
        position: usize,
        dim: usize,
    },
    /// Sparse indices must be strictly increasing (no duplicates).
    #[error("indices are not strictly increasing at position {position}")]
    IndicesNotIncreasing { position: usize },
    /// A quantization code outside the format's range.
    #[error("code {code} at position {position} exceeds {max}")]
    CodeOutOfRange {
        code: u32,
        position: usize,
        max: u32,
    },
    /// Padding bits after the last code are not zero.
    #[error("padding bits are not zero")]
    NonZeroPadding,
    /// The output vector has the wrong dimension.
    #[error("output has dimension {got}, expected {expected}")]
    Dimension { expected: usize, got: usize },
}

/// Why a vector could not be encoded.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum EncodeError {
    /// A value to send is NaN or infinite (or overflows the wire float):
    /// the iterate diverged.
    #[error("cannot send a non-finite value (coordinate {coordinate}); the iterate diverged")]
    NonFinite { coordinate: usize },
    /// The caller's buffer does not have [`Compressor::payload_len`] bytes,
    /// or the input the compressor's dimension.
    #[error("buffer of {got} bytes, the format needs {expected}")]
    Buffer { expected: usize, got: usize },
}

/// A compressor with its byte format.
pub trait Compressor: Send + std::fmt::Debug {
    /// The format's id in the message header.
    fn id(&self) -> CodecId;
    /// Dimension of the vectors it compresses.
    fn dim(&self) -> usize;
    /// How floats travel.
    fn wire_float(&self) -> WireFloat;
    /// Exact payload length of every message (all formats are fixed-size).
    fn payload_len(&self) -> usize;
    /// The paper's count of bits per message: 32 per float, `⌈log₂ d⌉` per
    /// index, `b` per quantized coordinate.
    fn nominal_bits(&self) -> u64;
    /// Its declared `(r, φ)`.
    fn contraction(&self) -> Contraction;
    /// Encodes `C(x)` into `out` (exactly [`Compressor::payload_len`] bytes),
    /// drawing any randomness from `rng`.
    fn encode(&mut self, x: &[f64], rng: &mut Rng, out: &mut [u8]) -> Result<(), EncodeError>;
    /// Decodes a payload into the dense vector `out` (length `d`).
    fn decode(&self, bytes: &[u8], out: &mut [f64]) -> Result<(), DecodeError>;
}

/// Which compressor, as written in a config:
/// `compressor = { kind = "top-k", k = 2 }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompressorSpec {
    /// `identity`, `top-k`, `rand-k`, `b-bit`, `qsgd` or `sign`.
    pub kind: String,
    /// Coordinates kept by `top-k` and `rand-k`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k: Option<u64>,
    /// Bits `b` of the `b-bit` quantizer, 1..=16.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bits: Option<u64>,
    /// Levels `s` of `qsgd`, 1..=65535.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub levels: Option<u64>,
}

/// Compressor kinds accepted in configs.
pub const COMPRESSOR_KINDS: [&str; 6] = ["identity", "top-k", "rand-k", "b-bit", "qsgd", "sign"];

impl CompressorSpec {
    /// The identity compressor.
    pub fn identity() -> Self {
        Self {
            kind: "identity".into(),
            k: None,
            bits: None,
            levels: None,
        }
    }

    /// Checks the spec against dimension `d`; the error says which key is
    /// wrong (relative to the compressor table).
    pub fn validate(&self, d: usize) -> Result<(), String> {
        let allow = |key: &str, present: bool, wanted: bool| -> Result<(), String> {
            if present && !wanted {
                Err(format!(
                    "{key}: not a parameter of compressor {:?}",
                    self.kind
                ))
            } else {
                Ok(())
            }
        };
        let kind = self.kind.as_str();
        if !COMPRESSOR_KINDS.contains(&kind) {
            return Err(format!(
                "kind: unknown compressor {kind:?}; expected one of {}",
                COMPRESSOR_KINDS.join(", ")
            ));
        }
        allow("k", self.k.is_some(), matches!(kind, "top-k" | "rand-k"))?;
        allow("bits", self.bits.is_some(), kind == "b-bit")?;
        allow("levels", self.levels.is_some(), kind == "qsgd")?;
        match kind {
            "top-k" | "rand-k" => match self.k {
                None => return Err(format!("k: required by compressor {kind:?}")),
                Some(k) if k == 0 || k as usize > d => {
                    return Err(format!("k: must be in 1..={d} (the dimension), got {k}"));
                }
                _ => {}
            },
            "b-bit" => match self.bits {
                None => return Err("bits: required by compressor \"b-bit\"".into()),
                Some(b) if !(1..=16).contains(&b) => {
                    return Err(format!("bits: must be in 1..=16, got {b}"));
                }
                _ => {}
            },
            "qsgd" => match self.levels {
                None => return Err("levels: required by compressor \"qsgd\"".into()),
                Some(s) if !(1..=65535).contains(&s) => {
                    return Err(format!("levels: must be in 1..=65535, got {s}"));
                }
                _ => {}
            },
            _ => {}
        }
        Ok(())
    }

    /// A short label: `identity`, `top-2`, `rand-5`, `2-bit`, `qsgd-4`, `sign`.
    pub fn label(&self) -> String {
        match self.kind.as_str() {
            "top-k" => format!("top-{}", self.k.unwrap_or(0)),
            "rand-k" => format!("rand-{}", self.k.unwrap_or(0)),
            "b-bit" => format!("{}-bit", self.bits.unwrap_or(0)),
            "qsgd" => format!("qsgd-{}", self.levels.unwrap_or(0)),
            other => other.to_string(),
        }
    }

    /// Builds the compressor for dimension `d`; validates first.
    pub fn build(&self, d: usize, wire: WireFloat) -> Result<Box<dyn Compressor>, String> {
        self.validate(d)?;
        Ok(match self.kind.as_str() {
            "identity" => Box::new(Identity::new(d, wire)),
            "top-k" => Box::new(TopK::new(d, self.k.unwrap_or(1) as usize, wire)),
            "rand-k" => Box::new(RandK::new(d, self.k.unwrap_or(1) as usize, wire)),
            "b-bit" => Box::new(Quantizer::paper_b_bit(
                d,
                self.bits.unwrap_or(1) as u32,
                wire,
            )),
            "qsgd" => Box::new(Quantizer::qsgd(d, self.levels.unwrap_or(1) as u32, wire)),
            "sign" => Box::new(ScaledSign::new(d, wire)),
            _ => unreachable!("validated above"),
        })
    }
}

/// Checks the common preconditions of `encode`.
#[inline]
pub(crate) fn check_encode_args(
    c: &dyn Compressor,
    x: &[f64],
    out: &[u8],
) -> Result<(), EncodeError> {
    if out.len() != c.payload_len() {
        return Err(EncodeError::Buffer {
            expected: c.payload_len(),
            got: out.len(),
        });
    }
    if x.len() != c.dim() {
        return Err(EncodeError::Buffer {
            expected: c.dim(),
            got: x.len(),
        });
    }
    Ok(())
}

/// Fails on the first non-finite value; the scan itself has no early exit,
/// so it vectorizes.
#[inline]
pub(crate) fn check_finite(x: &[f64]) -> Result<(), EncodeError> {
    let bad = x.iter().fold(false, |acc, v| acc | !v.is_finite());
    match bad {
        false => Ok(()),
        true => Err(EncodeError::NonFinite {
            coordinate: x.iter().position(|v| !v.is_finite()).unwrap_or(0),
        }),
    }
}

/// Checks the common preconditions of `decode`.
#[inline]
pub(crate) fn check_decode_args(
    c: &dyn Compressor,
    bytes: &[u8],
    out: &[f64],
) -> Result<(), DecodeError> {
    if out.len() != c.dim() {
        return Err(DecodeError::Dimension {
            expected: c.dim(),
            got: out.len(),
        });
    }
    if bytes.len() != c.payload_len() {
        return Err(DecodeError::Length {
            expected: c.payload_len(),
            got: bytes.len(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests;
