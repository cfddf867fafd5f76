//! The fused operations against the plain dfdx composition of the same maps
//! (values and gradients) and against central finite differences. Sizes
//! cover both the sequential and the multi-threaded paths of the kernels.

use approx::relative_eq;
use dfdx::nn::builders;
use dfdx::nn::modules::{Linear, Module, UnbiasedLinear};
use dfdx::prelude::*;
use learning::ops::{attention_pool, linear, linear_pair, stack, Activation, Then};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

type Owned = OwnedTape<f32, Cpu>;
const SLOPE: f32 = 0.2;
const D: usize = 16;
type Square = Linear<D, D, f32, Cpu>;

fn random(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect()
}

fn plain_leaky<S: Shape, T: Tape<f32, Cpu>>(x: Tensor<S, f32, Cpu, T>) -> Tensor<S, f32, Cpu, T> {
    x.retaped::<T>() * SLOPE + x.relu() * (1.0 - SLOPE)
}

fn close(a: &[f32], b: &[f32], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= 1e-4 + 1e-4 * y.abs(), "{what}[{i}]: fused {x} vs plain {y}");
    }
}

/// `Σ y·r`: a loss whose gradient with respect to `y` is the fixed `r`.
fn weighted_sum<T: Tape<f32, Cpu>>(
    y: Tensor<(usize, Const<D>), f32, Cpu, T>,
    r: &[f32],
) -> Tensor<Rank0, f32, Cpu, T> {
    let rows = y.shape().0;
    let r = y.device().tensor_from_vec(r.to_vec(), (rows, Const::<D>));
    (y * r).sum()
}

/// `Σ y·r` in f64, for finite differences.
fn loss_f64<T: Tape<f32, Cpu>>(y: Tensor<(usize, Const<D>), f32, Cpu, T>, r: &[f32]) -> f64 {
    y.as_vec().iter().zip(r).map(|(y, r)| *y as f64 * *r as f64).sum()
}

/// Checks the directional derivative `⟨∇L, d⟩` against `(L(x + εd) − L(x − εd)) / 2ε`
/// along a direction `d` on 32 random coordinates (few enough that hardly
/// any leaky ReLU kink lies within ±ε).
fn finite_difference(
    grad: &[f32],
    x: &[f32],
    rng: &mut ChaCha8Rng,
    loss: impl Fn(&[f32]) -> f64,
    what: &str,
) {
    let mut d = vec![0.0f32; x.len()];
    for _ in 0..32 {
        d[rng.gen_range(0..x.len())] = rng.gen_range(-1.0..1.0);
    }
    let eps = 1e-4f32;
    let shifted = |s: f32| x.iter().zip(&d).map(|(x, d)| x + s * d).collect::<Vec<_>>();
    let numeric = (loss(&shifted(eps)) - loss(&shifted(-eps))) / (2.0 * eps as f64);
    let analytic: f64 = grad.iter().zip(&d).map(|(g, d)| *g as f64 * *d as f64).sum();
    assert!(
        relative_eq!(numeric, analytic, epsilon = 1e-2, max_relative = 1e-2),
        "{what}: {numeric} vs {analytic}"
    );
}

#[test]
fn linear_matches_dfdx_and_finite_differences() {
    let dev = Cpu::seed_from_u64(0);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for (rows, act) in
        [(5, Activation::Leaky(SLOPE)), (4500, Activation::Leaky(SLOPE)), (7, Activation::Identity)]
    {
        let layer: Linear<D, D, f32, Cpu> = dev.build_module::<builders::Linear<D, D>, f32>();
        let xv = random(&mut rng, rows * D);
        let r = random(&mut rng, rows * D);
        let x = dev.tensor_from_vec(xv.clone(), (rows, Const::<D>));

        let fused = linear(&layer, x.leaky_trace(), act);
        let fused_y = fused.as_vec();
        let gf = weighted_sum(fused, &r).backward();
        let plain = layer.forward(x.leaky_trace());
        let plain = if act == Activation::Identity { plain } else { plain_leaky(plain) };
        let plain_y = plain.as_vec();
        let gp = weighted_sum(plain, &r).backward();
        close(&fused_y, &plain_y, "y");
        close(&gf.get(&x).as_vec(), &gp.get(&x).as_vec(), "dx");
        close(&gf.get(&layer.weight).as_vec(), &gp.get(&layer.weight).as_vec(), "dW");
        close(&gf.get(&layer.bias).as_vec(), &gp.get(&layer.bias).as_vec(), "db");

        let loss = |v: &[f32]| {
            let x = dev.tensor_from_vec(v.to_vec(), (rows, Const::<D>));
            loss_f64(linear(&layer, x, act), &r)
        };
        finite_difference(&gf.get(&x).as_vec(), &xv, &mut rng, loss, "dx");
        if rows < 100 {
            // A weight moves every row: on many rows some output always sits within ±ε of the kink.
            let wv = layer.weight.as_vec();
            let loss_w = |v: &[f32]| {
                let mut l = layer.clone();
                l.weight.copy_from(v);
                loss_f64(linear(&l, x.clone(), act), &r)
            };
            finite_difference(&gf.get(&layer.weight).as_vec(), &wv, &mut rng, loss_w, "dW");
        }
    }
}

#[test]
fn linear_pair_matches_dfdx_and_finite_differences() {
    const B: usize = 3;
    let dev = Cpu::seed_from_u64(2);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for rows in [6, 2500] {
        let la: Linear<D, D, f32, Cpu> = dev.build_module::<builders::Linear<D, D>, f32>();
        let lb: UnbiasedLinear<B, D, f32, Cpu> = dev.build_module::<builders::UnbiasedLinear<B, D>, f32>();
        let (av, bv) = (random(&mut rng, rows * D), random(&mut rng, rows * B));
        let r = random(&mut rng, rows * D);
        let a = dev.tensor_from_vec(av.clone(), (rows, Const::<D>));
        let b = dev.tensor_from_vec(bv.clone(), (rows, Const::<B>));
        let act = Activation::Leaky(SLOPE);

        let fused = linear_pair((&la, a.leaky_trace()), (&lb, b.retaped::<Owned>()), act);
        let fused_y = fused.as_vec();
        let gf = weighted_sum(fused, &r).backward();
        let plain = plain_leaky(la.forward(a.leaky_trace()) + lb.forward(b.retaped::<Owned>()));
        let plain_y = plain.as_vec();
        let gp = weighted_sum(plain, &r).backward();
        close(&fused_y, &plain_y, "y");
        for (what, f, p) in [
            ("da", gf.get(&a).as_vec(), gp.get(&a).as_vec()),
            ("db", gf.get(&b).as_vec(), gp.get(&b).as_vec()),
            ("dWa", gf.get(&la.weight).as_vec(), gp.get(&la.weight).as_vec()),
            ("dbias", gf.get(&la.bias).as_vec(), gp.get(&la.bias).as_vec()),
            ("dWb", gf.get(&lb.weight).as_vec(), gp.get(&lb.weight).as_vec()),
        ] {
            close(&f, &p, what);
        }
        let loss = |v: &[f32]| {
            let b = dev.tensor_from_vec(v.to_vec(), (rows, Const::<B>));
            loss_f64(linear_pair((&la, a.clone()), (&lb, b), act), &r)
        };
        finite_difference(&gf.get(&b).as_vec(), &bv, &mut rng, loss, "db");
    }
}

/// Three layers as one fused stack: leaky, leaky, none.
fn three<T: Tape<f32, Cpu>>(
    layers: &[Square],
    x: Tensor<(usize, Const<D>), f32, Cpu, T>,
) -> Tensor<(usize, Const<D>), f32, Cpu, T> {
    let leaky = Activation::Leaky(SLOPE);
    let rest = vec![Then::new(&layers[1], leaky), Then::new(&layers[2], Activation::Identity)];
    stack((&layers[0], leaky), rest, x)
}

#[test]
fn stack_matches_dfdx_and_finite_differences() {
    let dev = Cpu::seed_from_u64(8);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for rows in [9, 4500] {
        let layers: Vec<Square> = (0..3).map(|_| dev.build_module::<builders::Linear<D, D>, f32>()).collect();
        let (xv, r) = (random(&mut rng, rows * D), random(&mut rng, rows * D));
        let x = dev.tensor_from_vec(xv.clone(), (rows, Const::<D>));
        let fused = three(&layers, x.leaky_trace());
        let fused_y = fused.as_vec();
        let gf = weighted_sum(fused, &r).backward();
        let plain = layers[2]
            .forward(plain_leaky(layers[1].forward(plain_leaky(layers[0].forward(x.leaky_trace())))));
        let plain_y = plain.as_vec();
        let gp = weighted_sum(plain, &r).backward();
        close(&fused_y, &plain_y, "y");
        close(&gf.get(&x).as_vec(), &gp.get(&x).as_vec(), "dx");
        for (i, l) in layers.iter().enumerate() {
            close(&gf.get(&l.weight).as_vec(), &gp.get(&l.weight).as_vec(), &format!("dW{i}"));
            close(&gf.get(&l.bias).as_vec(), &gp.get(&l.bias).as_vec(), &format!("db{i}"));
        }
        let loss =
            |v: &[f32]| loss_f64(three(&layers, dev.tensor_from_vec(v.to_vec(), (rows, Const::<D>))), &r);
        finite_difference(&gf.get(&x).as_vec(), &xv, &mut rng, loss, "dx");
    }
}

/// The attention of the unfused network: keys and values for every padded
/// intruder slot, a −10⁹ score on padding and weights multiplied by the mask.
fn plain_attention<T: Tape<f32, Cpu> + Merge<T>>(
    own: Tensor<(usize, Const<D>), f32, Cpu, T>,
    h_padded: Tensor<(usize, Const<D>), f32, Cpu, T>,
    mask: Tensor<(usize, usize), f32, Cpu>,
    (q, k, v): (&Square, &Square, &Square),
) -> Tensor<(usize, Const<D>), f32, Cpu, T> {
    let (b, slots) = *mask.shape();
    let shape3 = (b, slots, Const::<D>);
    let keys = k.forward(h_padded.retaped::<T>()).reshape_like(&shape3);
    let values = v.forward(h_padded).reshape_like(&shape3);
    let query = q.forward(own).broadcast_like::<_, Axis<1>>(&shape3);
    let scores = (query * keys).sum::<(usize, usize), Axis<2>>() * (1.0 / (D as f32).sqrt());
    let penalty = (mask.clone() - 1.0) * 1e9;
    let weights = (scores + penalty).softmax::<Axis<1>>() * mask;
    (weights.broadcast_like::<_, Axis<2>>(&shape3) * values).sum::<(usize, Const<D>), Axis<1>>()
}

#[test]
fn attention_pool_matches_dfdx_and_finite_differences() {
    let dev = Cpu::seed_from_u64(4);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for b in [4usize, 300] {
        let layers: Vec<Linear<D, D, f32, Cpu>> =
            (0..3).map(|_| dev.build_module::<builders::Linear<D, D>, f32>()).collect();
        let qkv = (&layers[0], &layers[1], &layers[2]);
        // Ragged counts, with ownships alone (0) among them.
        let counts: Vec<usize> = (0..b).map(|i| if i % 3 == 0 { 0 } else { rng.gen_range(1..7) }).collect();
        let slots = *counts.iter().max().unwrap();
        let offsets: Vec<u32> = std::iter::once(0)
            .chain(counts.iter().scan(0u32, |a, &c| {
                *a += c as u32;
                Some(*a)
            }))
            .collect();
        let n = offsets[b] as usize;
        let (ov, hv, r) = (random(&mut rng, b * D), random(&mut rng, n * D), random(&mut rng, b * D));
        let own = dev.tensor_from_vec(ov.clone(), (b, Const::<D>));
        let h = dev.tensor_from_vec(hv.clone(), (n, Const::<D>));
        let (mut padded, mut mask) = (vec![0.0; b * slots * D], vec![0.0; b * slots]);
        for i in 0..b {
            let (a, c) = (offsets[i] as usize, counts[i]);
            padded[i * slots * D..(i * slots + c) * D].copy_from_slice(&hv[a * D..(a + c) * D]);
            mask[i * slots..i * slots + c].fill(1.0);
        }
        let hp = dev.tensor_from_vec(padded, (b * slots, Const::<D>));
        let mask = dev.tensor_from_vec(mask, (b, slots));

        let fused = attention_pool(own.leaky_trace(), h.retaped::<Owned>(), &offsets, qkv);
        let fused_y = fused.as_vec();
        let gf = weighted_sum(fused, &r).backward();
        let plain = plain_attention(own.leaky_trace(), hp.retaped::<Owned>(), mask, qkv);
        let plain_y = plain.as_vec();
        let gp = weighted_sum(plain, &r).backward();
        close(&fused_y, &plain_y, "pooled");
        close(&gf.get(&own).as_vec(), &gp.get(&own).as_vec(), "d_own");
        let (dh, dhp) = (gf.get(&h).as_vec(), gp.get(&hp).as_vec());
        for i in 0..b {
            let (a, c) = (offsets[i] as usize, counts[i]);
            close(&dh[a * D..(a + c) * D], &dhp[i * slots * D..(i * slots + c) * D], "dh");
            assert!(dhp[(i * slots + c) * D..(i + 1) * slots * D].iter().all(|g| *g == 0.0), "padding");
        }
        for (l, name) in layers.iter().zip(["query", "key", "value"]) {
            close(&gf.get(&l.weight).as_vec(), &gp.get(&l.weight).as_vec(), name);
            if name != "key" {
                close(&gf.get(&l.bias).as_vec(), &gp.get(&l.bias).as_vec(), name);
            } else {
                // The key bias shifts every score of an ownship alike: its gradient is 0.
                assert!(gp.get(&l.bias).as_vec().iter().all(|g| g.abs() < 1e-4));
            }
        }
        for (i, &c) in counts.iter().enumerate() {
            if c == 0 {
                assert!(fused_y[i * D..(i + 1) * D].iter().all(|y| *y == 0.0), "an ownship alone pools to 0");
            }
        }

        let loss_h = |v: &[f32]| {
            let h = dev.tensor_from_vec(v.to_vec(), (n, Const::<D>));
            loss_f64(attention_pool(own.clone(), h, &offsets, qkv), &r)
        };
        finite_difference(&dh, &hv, &mut rng, loss_h, "dh");
        let loss_own = |v: &[f32]| {
            let own = dev.tensor_from_vec(v.to_vec(), (b, Const::<D>));
            loss_f64(attention_pool(own, h.clone(), &offsets, qkv), &r)
        };
        finite_difference(&gf.get(&own).as_vec(), &ov, &mut rng, loss_own, "d_own");
    }
}

#[test]
fn results_are_the_same_on_one_thread_or_two() {
    // Sizes above every threading threshold: threaded products, sliced
    // weight gradients, parallel element-wise passes, split inference.
    let compute = || {
        let dev = Cpu::seed_from_u64(6);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let layer: Linear<128, 128, f32, Cpu> = dev.build_module::<builders::Linear<128, 128>, f32>();
        let rows = 9000;
        let x = dev.tensor_from_vec(random(&mut rng, rows * 128), (rows, Const::<128>));
        let y = linear(&layer, x.leaky_trace(), Activation::Leaky(SLOPE));
        let r = dev.tensor_from_vec(random(&mut rng, rows * 128), (rows, Const::<128>));
        let ys = y.as_vec();
        let g = (y * r).sum().backward();
        let net = learning::Network::<f32, Cpu>::new(&dev);
        let frozen = learning::infer::Frozen::new(&net, learning::Framework::Maasa);
        let batch = learning::rollout::Samples::synthetic(300, 10, 8).rows();
        let mut ws = learning::infer::Workspace::default();
        let out = frozen.infer(&batch, &mut ws);
        let inferred: Vec<f32> = out.probs.iter().flatten().chain(out.values).copied().collect();
        (ys, g.get(&x).as_vec(), g.get(&layer.weight).as_vec(), g.get(&layer.bias).as_vec(), inferred)
    };
    let pool = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
    assert!(pool(1).install(compute) == pool(2).install(compute), "bit-for-bit the same");
}
