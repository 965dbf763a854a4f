//! Encode and decode of every compressor at d = 10, 10³ and 10⁶, with the
//! input size in bytes of f32 (4 d) as throughput, next to a plain memory
//! copy of the same bytes: the physical limit.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rand_distr::{Distribution, StandardNormal};
use shared::compress::{CodecId, CompressorSpec, WireFloat};
use shared::rng::{self, Purpose};
use std::hint::black_box;

/// Every compressor: Top-1% and rand-1%, the 2-bit quantizer, QSGD-4.
fn specs(d: usize) -> Vec<CompressorSpec> {
    CodecId::ALL
        .into_iter()
        .map(|codec| {
            let value = match codec {
                CodecId::TopK | CodecId::RandK => (d / 100).max(1) as u64,
                CodecId::BBit => 2,
                CodecId::Qsgd => 4,
                CodecId::Identity | CodecId::Sign => 0,
            };
            CompressorSpec::new(codec, value)
        })
        .collect()
}

fn input(d: usize) -> Vec<f64> {
    let mut r = rng::stream(1, 0, Purpose::Data);
    (0..d).map(|_| StandardNormal.sample(&mut r)).collect()
}

fn compressors(c: &mut Criterion) {
    for d in [10usize, 1_000, 1_000_000] {
        let x = input(d);
        let mut g = c.benchmark_group(format!("compress/d={d}"));
        g.throughput(Throughput::Bytes(4 * d as u64));
        if d >= 1_000_000 {
            g.sample_size(20);
        }
        let src: Vec<f32> = x.iter().map(|&v| v as f32).collect();
        let mut dst = vec![0f32; d];
        g.bench_function("memcpy-f32", |b| {
            b.iter(|| {
                dst.copy_from_slice(black_box(&src));
                black_box(&dst);
            })
        });
        for spec in specs(d) {
            let mut comp = spec.build(d, WireFloat::F32).expect("valid");
            let mut buf = vec![0u8; comp.payload_len()];
            let mut r = rng::stream(2, 0, Purpose::Compressor);
            g.bench_function(BenchmarkId::new("encode", spec.label()), |b| {
                b.iter(|| {
                    comp.encode(black_box(&x), &mut r, &mut buf)
                        .expect("encodes")
                })
            });
            let mut out = vec![0.0; d];
            g.bench_function(BenchmarkId::new("decode", spec.label()), |b| {
                b.iter(|| comp.decode(black_box(&buf), &mut out).expect("decodes"))
            });
        }
        g.finish();
    }
}

criterion_group!(benches, compressors);
criterion_main!(benches);
