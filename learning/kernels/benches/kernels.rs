//! The kernels alone: a dense layer (2,048 rows, 256 → 256, leaky) and a
//! ragged attention pooling (256 ownships, 10 intruder rows each, width
//! 128), in the precision of the thread's scope (f32 here; bf16 where the
//! CPU runs it: AMX tiles or AVX512-BF16). `cargo bench -p kernels`.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use kernels::{attention, dense, AttentionState, AttentionWeights, DenseInput, Segments, WeightView};

/// Deterministic values in [−0.5, 0.5).
fn values(n: usize, salt: u32) -> Vec<f32> {
    (0u32..).take(n).map(|i| ((i.wrapping_mul(2_654_435_761) ^ salt) % 1000) as f32 / 1000.0 - 0.5).collect()
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("kernels");
    let (rows, width) = (2048, 256);
    let (x, w, b) = (values(rows * width, 1), values(width * width, 2), values(width, 3));
    let mut y = Vec::new();
    g.throughput(Throughput::Elements(rows as u64));
    g.bench_function("dense_2048x256x256_leaky", |bench| {
        bench.iter(|| {
            dense(
                &mut y,
                rows,
                &[DenseInput { x: &x, w: WeightView::plain(&w), cols: width }],
                &b,
                Some(0.2),
                None,
            );
            y[0]
        })
    });

    let (own, per, d) = (256usize, 10u32, 128);
    let offsets: Vec<u32> = (0u32..).take(own + 1).map(|i| i * per).collect();
    let (q, h) = (values(own * d, 4), values(offsets[own] as usize * d, 5));
    let (wq, bq, wk, wv, bv) =
        (values(d * d, 6), values(d, 7), values(d * d, 8), values(d * d, 9), values(d, 10));
    let (mut st, mut pooled) = (AttentionState::default(), Vec::new());
    g.throughput(Throughput::Elements(own as u64));
    g.bench_function("attention_256x10x128", |bench| {
        bench.iter(|| {
            let weights = AttentionWeights {
                query: Some((WeightView::plain(&wq), &bq)),
                wk: &wk,
                wv: WeightView::plain(&wv),
                bv: Some(&bv),
            };
            attention(
                &q,
                &h,
                Segments { offsets: &offsets, d, scale: 1.0 / (d as f32).sqrt() },
                weights,
                &mut st,
                &mut pooled,
            );
            pooled[0]
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
