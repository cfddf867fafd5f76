//! The fused operations against the plain dfdx composition of the same maps
//! (values and gradients) and against central finite differences. Sizes
//! cover both the sequential and the multi-threaded paths of the kernels.
//!
//! Each op is also checked with its products in bf16 (AMX tiles or AVX512-BF16) against
//! plain f32 dfdx, within the bf16 tolerance of [`close`]; the finite
//! differences are f32 only (a step of 1e-4 is below bf16's resolution).
//! Without either unit those tests say that they skipped; under `CI=true` on a CPU
//! that lists `amx_bf16` or `avx512_bf16`, they must run.

use approx::relative_eq;
use dfdx::nn::builders;
use dfdx::nn::modules::{Linear, Module, UnbiasedLinear};
use dfdx::prelude::*;
use learning::ops::{attention_pool, linear, linear_pair, stack, Activation, Attention, NextLayer};
use learning::{with_precision, Precision};
use proptest::strategy::Strategy;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

type Owned = OwnedTape<f32, Cpu>;
const SLOPE: f32 = 0.2;
const D: usize = 16;
type Square = Linear<D, D, f32, Cpu>;

/// Values in ±1, exact in bf16: a bf16 product then differs from the f32
/// one only in how its sums are rounded, and the leaky ReLU's kinks fall
/// on the same side in both (the products are checked on other inputs below).
fn random(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| half::bf16::from_f32(rng.gen_range(-1.0f32..1.0)).to_f32()).collect()
}

/// `t`'s values rounded to bf16.
fn round_in_place<S: Shape>(t: &mut Tensor<S, f32, Cpu>) {
    let v: Vec<f32> = t.as_vec().iter().map(|x| half::bf16::from_f32(*x).to_f32()).collect();
    t.copy_from(&v);
}

/// A fresh layer with bf16-exact weights and bias.
fn layer<const I: usize, const O: usize>(dev: &Cpu) -> Linear<I, O, f32, Cpu> {
    let mut l = dev.build_module::<builders::Linear<I, O>, f32>();
    round_in_place(&mut l.weight);
    round_in_place(&mut l.bias);
    l
}

fn plain_leaky<S: Shape, T: Tape<f32, Cpu>>(x: Tensor<S, f32, Cpu, T>) -> Tensor<S, f32, Cpu, T> {
    x.retaped::<T>() * SLOPE + x.relu() * (1.0 - SLOPE)
}

/// Fused `a` against plain f32 `b`. In f32, every element within 1e-4
/// (absolute and relative). In bf16, the whole within a relative L2 error
/// of 2⁻⁵, `‖a − b‖ ≤ 2⁻⁵‖b‖ + 1e-4·√n`: inputs rounded to 8 significant bits
/// err by 2⁻⁹ each, and an output whose pre-activation lies within that
/// error of a leaky ReLU's kink takes the other slope, so single elements
/// may differ by more.
fn close(p: Precision, a: &[f32], b: &[f32], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    match p {
        Precision::F32 => {
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                assert!((x - y).abs() <= 1e-4 + 1e-4 * y.abs(), "{what}[{i}]: fused {x} vs plain {y}");
            }
        }
        Precision::Bf16 => {
            let norm = |v: &mut dyn Iterator<Item = f64>| v.map(|x| x * x).sum::<f64>().sqrt();
            let err = norm(&mut a.iter().zip(b).map(|(x, y)| (x - y) as f64));
            let size = norm(&mut b.iter().map(|y| *y as f64));
            let bound = size / 32.0 + 1e-4 * (b.len() as f64).sqrt();
            assert!(
                err <= bound,
                "{what} (bf16): ‖fused − plain‖ = {err:e} > {bound:e} (‖plain‖ = {size:e})"
            );
        }
    }
}

/// Whether the bf16 tests can run here (they print that they skipped if not).
#[allow(clippy::print_stderr)]
fn bf16_here() -> bool {
    if Precision::Bf16.supported() {
        return true;
    }
    let listed = std::fs::read_to_string("/proc/cpuinfo")
        .is_ok_and(|c| c.contains("amx_bf16") || c.contains("avx512_bf16"));
    assert!(
        !(listed && std::env::var("CI").as_deref() == Ok("true")),
        "this CPU lists amx_bf16 or avx512_bf16 but bf16 does not run: the bf16 tests must run in CI"
    );
    eprintln!("skipped: no bf16 unit here ({})", learning::PrecisionUnavailable);
    false
}

/// Runs the check `f` in f32, then in bf16 where the machine runs it.
fn both(f: impl Fn(Precision)) {
    f(Precision::F32);
    if bf16_here() {
        with_precision(Precision::Bf16, || f(Precision::Bf16));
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
    p: Precision,
    grad: &[f32],
    x: &[f32],
    rng: &mut ChaCha8Rng,
    loss: impl Fn(&[f32]) -> f64,
    what: &str,
) {
    if p != Precision::F32 {
        return;
    }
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
    both(|p| {
        let dev = Cpu::seed_from_u64(0);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for (rows, act) in
            [(5, Activation::Leaky(SLOPE)), (4500, Activation::Leaky(SLOPE)), (7, Activation::Identity)]
        {
            let layer: Linear<D, D, f32, Cpu> = layer(&dev);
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
            close(p, &fused_y, &plain_y, "y");
            close(p, &gf.get(&x).as_vec(), &gp.get(&x).as_vec(), "dx");
            close(p, &gf.get(&layer.weight).as_vec(), &gp.get(&layer.weight).as_vec(), "dW");
            close(p, &gf.get(&layer.bias).as_vec(), &gp.get(&layer.bias).as_vec(), "db");

            let loss = |v: &[f32]| {
                let x = dev.tensor_from_vec(v.to_vec(), (rows, Const::<D>));
                loss_f64(linear(&layer, x, act), &r)
            };
            finite_difference(p, &gf.get(&x).as_vec(), &xv, &mut rng, loss, "dx");
            if rows < 100 {
                // A weight moves every row: on many rows some output always sits within ±ε of the kink.
                let wv = layer.weight.as_vec();
                let loss_w = |v: &[f32]| {
                    let mut l = layer.clone();
                    l.weight.copy_from(v);
                    loss_f64(linear(&l, x.clone(), act), &r)
                };
                finite_difference(p, &gf.get(&layer.weight).as_vec(), &wv, &mut rng, loss_w, "dW");
            }
        }
    });
}

#[test]
fn linear_pair_matches_dfdx_and_finite_differences() {
    both(|p| {
        const B: usize = 3;
        let dev = Cpu::seed_from_u64(2);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for rows in [6, 2500] {
            let la: Linear<D, D, f32, Cpu> = layer(&dev);
            let mut lb: UnbiasedLinear<B, D, f32, Cpu> =
                dev.build_module::<builders::UnbiasedLinear<B, D>, f32>();
            round_in_place(&mut lb.weight);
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
            close(p, &fused_y, &plain_y, "y");
            for (what, fused, plain) in [
                ("da", gf.get(&a).as_vec(), gp.get(&a).as_vec()),
                ("db", gf.get(&b).as_vec(), gp.get(&b).as_vec()),
                ("dWa", gf.get(&la.weight).as_vec(), gp.get(&la.weight).as_vec()),
                ("dbias", gf.get(&la.bias).as_vec(), gp.get(&la.bias).as_vec()),
                ("dWb", gf.get(&lb.weight).as_vec(), gp.get(&lb.weight).as_vec()),
            ] {
                close(p, &fused, &plain, what);
            }
            let loss = |v: &[f32]| {
                let b = dev.tensor_from_vec(v.to_vec(), (rows, Const::<B>));
                loss_f64(linear_pair((&la, a.clone()), (&lb, b), act), &r)
            };
            finite_difference(p, &gf.get(&b).as_vec(), &bv, &mut rng, loss, "db");
        }
    });
}

/// Three layers as one fused stack: leaky, leaky, none.
fn three<T: Tape<f32, Cpu>>(
    layers: &[Square],
    x: Tensor<(usize, Const<D>), f32, Cpu, T>,
) -> Tensor<(usize, Const<D>), f32, Cpu, T> {
    let leaky = Activation::Leaky(SLOPE);
    let rest = vec![NextLayer::new(&layers[1], leaky), NextLayer::new(&layers[2], Activation::Identity)];
    stack((&layers[0], leaky), rest, x)
}

#[test]
fn stack_matches_dfdx_and_finite_differences() {
    both(|p| {
        let dev = Cpu::seed_from_u64(8);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for rows in [9, 4500] {
            let layers: Vec<Square> = (0..3).map(|_| layer(&dev)).collect();
            let (xv, r) = (random(&mut rng, rows * D), random(&mut rng, rows * D));
            let x = dev.tensor_from_vec(xv.clone(), (rows, Const::<D>));
            let fused = three(&layers, x.leaky_trace());
            let fused_y = fused.as_vec();
            let gf = weighted_sum(fused, &r).backward();
            let plain = layers[2]
                .forward(plain_leaky(layers[1].forward(plain_leaky(layers[0].forward(x.leaky_trace())))));
            let plain_y = plain.as_vec();
            let gp = weighted_sum(plain, &r).backward();
            close(p, &fused_y, &plain_y, "y");
            close(p, &gf.get(&x).as_vec(), &gp.get(&x).as_vec(), "dx");
            for (i, l) in layers.iter().enumerate() {
                close(p, &gf.get(&l.weight).as_vec(), &gp.get(&l.weight).as_vec(), &format!("dW{i}"));
                close(p, &gf.get(&l.bias).as_vec(), &gp.get(&l.bias).as_vec(), &format!("db{i}"));
            }
            let loss =
                |v: &[f32]| loss_f64(three(&layers, dev.tensor_from_vec(v.to_vec(), (rows, Const::<D>))), &r);
            finite_difference(p, &gf.get(&x).as_vec(), &xv, &mut rng, loss, "dx");
        }
    });
}

/// The attention of the unfused network: keys and values for every padded
/// intruder slot, a −10⁹ score on padding and weights multiplied by the
/// mask; in the authors' form, the ownship row as the query, no scaling,
/// and `tanh` of the value layer without its bias on the weighted sum.
fn plain_attention<T: Tape<f32, Cpu> + Merge<T>>(
    own: Tensor<(usize, Const<D>), f32, Cpu, T>,
    h_padded: Tensor<(usize, Const<D>), f32, Cpu, T>,
    mask: Tensor<(usize, usize), f32, Cpu>,
    (q, k, v): (&Square, &Square, &Square),
    form: Attention,
) -> Tensor<(usize, Const<D>), f32, Cpu, T> {
    let (b, slots) = *mask.shape();
    let shape3 = (b, slots, Const::<D>);
    let keys = k.forward(h_padded.retaped::<T>()).reshape_like(&shape3);
    let query = match form {
        Attention::Scaled => q.forward(own),
        Attention::Authors => own,
    };
    let query = query.broadcast_like::<_, Axis<1>>(&shape3);
    let scores = (query * keys).sum::<(usize, usize), Axis<2>>() * form.scale(D);
    let penalty = (mask.clone() - 1.0) * 1e9;
    let weights = (scores + penalty).softmax::<Axis<1>>() * mask;
    let weights = weights.broadcast_like::<_, Axis<2>>(&shape3);
    match form {
        Attention::Scaled => {
            let values = v.forward(h_padded).reshape_like(&shape3);
            (weights * values).sum::<(usize, Const<D>), Axis<1>>()
        }
        Attention::Authors => {
            let mean = (weights * h_padded.reshape_like(&shape3)).sum::<(usize, Const<D>), Axis<1>>();
            let bias = v.bias.clone().broadcast_like(&(b, Const::<D>));
            (v.forward(mean) - bias).tanh()
        }
    }
}

#[test]
fn attention_pool_matches_dfdx_and_finite_differences() {
    both(|p| {
        let dev = Cpu::seed_from_u64(4);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for (b, form) in
            [4usize, 300].into_iter().flat_map(|b| [(b, Attention::Scaled), (b, Attention::Authors)])
        {
            let layers: Vec<Linear<D, D, f32, Cpu>> = (0..3).map(|_| layer(&dev)).collect();
            let qkv = (&layers[0], &layers[1], &layers[2]);
            // Ragged counts, with ownships alone (0) among them.
            let counts: Vec<usize> =
                (0..b).map(|i| if i % 3 == 0 { 0 } else { rng.gen_range(1..7) }).collect();
            let slots = *counts.iter().max().unwrap();
            let offsets: Vec<u32> = std::iter::once(0)
                .chain(counts.iter().scan(0u32, |a, &c| {
                    *a += u32::try_from(c).unwrap();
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

            let fused = attention_pool(own.leaky_trace(), h.retaped::<Owned>(), &offsets, qkv, form);
            let fused_y = fused.as_vec();
            let gf = weighted_sum(fused, &r).backward();
            let plain = plain_attention(own.leaky_trace(), hp.retaped::<Owned>(), mask, qkv, form);
            let plain_y = plain.as_vec();
            let gp = weighted_sum(plain, &r).backward();
            close(p, &fused_y, &plain_y, "pooled");
            close(p, &gf.get(&own).as_vec(), &gp.get(&own).as_vec(), "d_own");
            let (dh, dhp) = (gf.get(&h).as_vec(), gp.get(&hp).as_vec());
            for i in 0..b {
                let (a, c) = (offsets[i] as usize, counts[i]);
                close(p, &dh[a * D..(a + c) * D], &dhp[i * slots * D..(i * slots + c) * D], "dh");
                assert!(dhp[(i * slots + c) * D..(i + 1) * slots * D].iter().all(|g| *g == 0.0), "padding");
            }
            // What the form leaves out has a true gradient of 0 (the key bias
            // shifts every score of an ownship alike); the fused op gives it none.
            let unused: &[&str] = match form {
                Attention::Scaled => &["key.bias"],
                Attention::Authors => &["key.bias", "value.bias"],
            };
            let check = |what: String, fused: &dyn Fn() -> Vec<f32>, plain: Vec<f32>| {
                if unused.contains(&what.as_str()) {
                    assert!(plain.iter().all(|g| g.abs() < 1e-4), "{form:?} {what}");
                } else {
                    close(p, &fused(), &plain, &format!("{form:?} {what}"));
                }
            };
            // The authors' form has no query layer: neither op puts it on the tape.
            let used = if form == Attention::Scaled { 0 } else { 1 };
            for (l, name) in layers.iter().zip(["query", "key", "value"]).skip(used) {
                check(format!("{name}.weight"), &|| gf.get(&l.weight).as_vec(), gp.get(&l.weight).as_vec());
                check(format!("{name}.bias"), &|| gf.get(&l.bias).as_vec(), gp.get(&l.bias).as_vec());
            }
            for (i, &c) in counts.iter().enumerate() {
                if c == 0 {
                    assert!(
                        fused_y[i * D..(i + 1) * D].iter().all(|y| *y == 0.0),
                        "an ownship alone pools to 0"
                    );
                }
            }

            let loss_h = |v: &[f32]| {
                let h = dev.tensor_from_vec(v.to_vec(), (n, Const::<D>));
                loss_f64(attention_pool(own.clone(), h, &offsets, qkv, form), &r)
            };
            finite_difference(p, &dh, &hv, &mut rng, loss_h, "dh");
            let loss_own = |v: &[f32]| {
                let own = dev.tensor_from_vec(v.to_vec(), (b, Const::<D>));
                loss_f64(attention_pool(own, h.clone(), &offsets, qkv, form), &r)
            };
            finite_difference(p, &gf.get(&own).as_vec(), &ov, &mut rng, loss_own, "d_own");
        }
    });
}

#[test]
fn results_are_the_same_on_one_thread_or_two() {
    // Sizes above every threading threshold: threaded products, sliced
    // weight gradients, parallel element-wise passes, split inference.
    let compute = |p: Precision| {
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
        let frozen =
            learning::infer::InferenceNet::new(&net, learning::Framework::Maasa).with_precision(p).unwrap();
        let batch = learning::rollout::Samples::synthetic(300, 10, 8).rows;
        let mut ws = learning::infer::Workspace::default();
        let out = frozen.infer(&batch, &mut ws);
        let inferred: Vec<f32> = out.probs.iter().flatten().chain(out.values).copied().collect();
        (ys, g.get(&x).as_vec(), g.get(&layer.weight).as_vec(), g.get(&layer.bias).as_vec(), inferred)
    };
    let pool = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
    both(|p| {
        let run = |n| pool(n).install(|| with_precision(p, || compute(p)));
        assert!(run(1) == run(2), "{p:?}: bit-for-bit the same");
    });
}

/// bf16 values in ±1 (exact in bf16, so a bf16 product of them is exact in f32).
fn bf16_exact(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| half::bf16::from_f32(rng.gen_range(-1.0f32..1.0)).to_f32()).collect()
}

/// `y = x·Wᵀ` (no bias, no activation) and, for the loss `Σ y·r`, `dx = r·W`
/// and `dW = rᵀ·x`, in bf16 tiles on bf16-exact inputs, against sums in
/// f64: only f32 accumulation separates them. Shapes off the tile sizes
/// (16 × 16 × 32) and deep weight gradients are covered.
fn exact_products<const I: usize, const O: usize>(rows: usize, rng: &mut ChaCha8Rng) {
    let dev = Cpu::seed_from_u64(9);
    let mut layer: Linear<I, O, f32, Cpu> = dev.build_module::<builders::Linear<I, O>, f32>();
    let (wv, xv, rv) = (bf16_exact(rng, O * I), bf16_exact(rng, rows * I), bf16_exact(rng, rows * O));
    layer.weight.copy_from(&wv);
    layer.bias.copy_from(&vec![0.0; O]);
    let x = dev.tensor_from_vec(xv.clone(), (rows, Const::<I>));
    let (y, g) = with_precision(Precision::Bf16, || {
        let y = linear(&layer, x.leaky_trace(), Activation::Identity);
        let yv = y.as_vec();
        let r = dev.tensor_from_vec(rv.clone(), (rows, Const::<O>));
        (yv, (y * r).sum().backward())
    });
    // Σ a_t b_t over `depth` terms, and the f32 rounding bound of summing them.
    let check = |got: f32, depth: usize, term: &dyn Fn(usize) -> (f32, f32), what: &str| {
        let (sum, abs) = (0..depth).map(term).fold((0.0f64, 0.0f64), |(s, a), (u, v)| {
            let t = u as f64 * v as f64;
            (s + t, a + t.abs())
        });
        let bound = depth as f64 * f32::EPSILON as f64 * abs + 1e-30;
        assert!((got as f64 - sum).abs() <= bound, "{what} ({rows}×{I}→{O}): {got} vs {sum} (bound {bound})");
    };
    let (dx, dw) = (g.get(&x).as_vec(), g.get(&layer.weight).as_vec());
    for i in 0..rows {
        for o in 0..O {
            check(y[i * O + o], I, &|j| (xv[i * I + j], wv[o * I + j]), "y");
        }
        for j in 0..I {
            check(dx[i * I + j], O, &|o| (rv[i * O + o], wv[o * I + j]), "dx");
        }
    }
    for o in 0..O {
        for j in 0..I {
            check(dw[o * I + j], rows, &|i| (rv[i * O + o], xv[i * I + j]), "dW");
        }
    }
}

#[test]
fn bf16_products_are_exact_on_bf16_inputs() {
    if !bf16_here() {
        return;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    exact_products::<16, 16>(5, &mut rng);
    exact_products::<10, 3>(33, &mut rng);
    exact_products::<40, 17>(70, &mut rng);
    exact_products::<128, 128>(64, &mut rng);
    exact_products::<8, 128>(5000, &mut rng);
}

proptest::proptest! {
    /// Through an identity weight, a bf16 product is the input rounded to
    /// bf16 (to nearest, ties to even) — the `half` crate's rounding.
    /// Subnormal inputs are outside: the tiles count them as 0. So are
    /// inputs above bf16's largest value: they round to infinity, and the
    /// identity's zeros then make NaNs of the other outputs (∞ · 0).
    #[test]
    fn bf16_rounding_is_to_nearest_even(x in proptest::collection::vec(
        (proptest::num::f32::NORMAL | proptest::num::f32::ZERO)
            .prop_filter("finite in bf16", |x| half::bf16::from_f32(*x).is_finite()), D)) {
        if bf16_here() {
            let dev = Cpu::seed_from_u64(11);
            let mut layer: Square = dev.build_module::<builders::Linear<D, D>, f32>();
            let eye: Vec<f32> = (0..D * D).map(|i| if i / D == i % D { 1.0 } else { 0.0 }).collect();
            layer.weight.copy_from(&eye);
            layer.bias.copy_from(&[0.0; D]);
            let xt = dev.tensor_from_vec(x.clone(), (1, Const::<D>));
            let y = with_precision(Precision::Bf16, || linear(&layer, xt, Activation::Identity).as_vec());
            for (x, y) in x.iter().zip(&y) {
                proptest::prop_assert_eq!(y.to_bits(), half::bf16::from_f32(*x).to_f32().to_bits(), "x = {:e}", x);
            }
        }
    }
}

#[test]
fn bf16_inference_is_close_to_f32() {
    if !bf16_here() {
        return;
    }
    let dev = Cpu::seed_from_u64(12);
    let net = learning::Network::<f32, Cpu>::new(&dev);
    let batch = learning::rollout::Samples::synthetic(200, 10, 13).rows;
    let run = |p: Precision| {
        let frozen =
            learning::infer::InferenceNet::new(&net, learning::Framework::Maasa).with_precision(p).unwrap();
        let mut ws = learning::infer::Workspace::default();
        let out = frozen.infer(&batch, &mut ws);
        let probs: Vec<f32> = out.probs.iter().flatten().copied().collect();
        let intent: Vec<f32> = out.intent.unwrap().iter().flatten().copied().collect();
        (probs, out.values.to_vec(), intent)
    };
    let (f, h) = (run(Precision::F32), run(Precision::Bf16));
    assert_ne!(f, h, "bf16 must actually round");
    close(Precision::Bf16, &h.0, &f.0, "action probabilities");
    close(Precision::Bf16, &h.1, &f.1, "values");
    close(Precision::Bf16, &h.2, &f.2, "intent probabilities");
}

/// The gradient of `Σ logits·r₁ + Σ value·r₂ + Σ intent·r₃` with respect to
/// every parameter of a MAASA network, by an SGD step of rate 1.
fn network_gradient(p: Precision) -> learning::params::NamedValues {
    use dfdx::optim::{Sgd, SgdConfig};
    let (n, k) = (256, 10);
    let dev = Cpu::seed_from_u64(21);
    let net = learning::Network::<f32, Cpu>::new(&dev);
    let s = learning::rollout::Samples::synthetic(n, k, 22);
    let input = learning::batch::gather(&dev, &s.rows, &(0..n).collect::<Vec<_>>());
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let (r1, r2, r3) = (random(&mut rng, n * 3), random(&mut rng, n), random(&mut rng, n * k * 3));
    let g = with_precision(p, || {
        let (_, tape) = input.own.clone().traced(net.alloc_grads()).split_tape();
        let out = net.forward(&input, learning::Framework::Maasa, tape);
        let l1 = (out.logits * dev.tensor_from_vec(r1, (n, Const::<3>))).sum();
        let l2 = (out.value * dev.tensor_from_vec(r2, (n,))).sum();
        let l3 =
            (out.intent.expect("MAASA with intruders") * dev.tensor_from_vec(r3, (n * k, Const::<3>))).sum();
        (l1 + l2 + l3).backward()
    });
    let mut stepped = net.clone();
    Sgd::new(&stepped, SgdConfig { lr: 1.0, momentum: None, weight_decay: None })
        .update(&mut stepped, &g)
        .unwrap();
    let (before, after) =
        (learning::params::export(&mut net.clone()), learning::params::export(&mut stepped));
    before
        .into_iter()
        .map(|(name, (shape, b))| {
            let grad = b.iter().zip(&after[&name].1).map(|(b, a)| b - a).collect();
            (name, (shape, grad))
        })
        .collect()
}

/// The whole network's backward pass in bf16 points where f32's does: each
/// parameter's gradient within a cosine of 0.98 of f32's (0.993 or more
/// measured; a product on a wrong operand would not be), its relative L2
/// error 5–12 % in the layers below the heads (the rounding of every
/// product's inputs, summed over 256 samples whose terms largely cancel).
#[test]
fn the_networks_bf16_gradient_points_where_f32s_does() {
    if !bf16_here() {
        return;
    }
    let (f, h) = (network_gradient(Precision::F32), network_gradient(Precision::Bf16));
    for (name, (_, a)) in &f {
        let b = &h[name].1;
        let dot: f64 = a.iter().zip(b).map(|(x, y)| f64::from(*x) * f64::from(*y)).sum();
        let norm = |v: &[f32]| v.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>().sqrt();
        let (na, nb) = (norm(a), norm(b));
        if na == 0.0 {
            // `key.bias`: no gradient in either (the softmax cancels it).
            assert_eq!(nb, 0.0, "{name}");
            continue;
        }
        let cos = dot / (na * nb);
        assert!(cos > 0.98, "{name}: cosine {cos} between the bf16 and f32 gradients");
    }
}
