//! A fixed workload to profile or count instructions on, repeatably
//! (`valgrind --tool=callgrind`, `perf record`), where criterion's timings
//! are too noisy to compare two kernels:
//!
//! ```sh
//! cargo build --release -p learning --example profile
//! RAYON_NUM_THREADS=1 valgrind --tool=callgrind target/release/examples/profile infer 256 20
//! RAYON_NUM_THREADS=1 perf record target/release/examples/profile ppo bf16 20
//! ```
//!
//! `infer B N`: N batched inferences of B ownships with 10 intruders each;
//! `ppo PRECISION N`: N PPO steps on 2,048 synthetic samples (one epoch,
//! one minibatch), as the `ppo_step_2048_k10` benchmark. Prints the median
//! wall time of one call.
#![allow(clippy::print_stdout, missing_docs)]

use dfdx::prelude::*;
use learning::infer::{InferenceNet, Workspace};
use learning::params::Adam;
use learning::ppo::update;
use learning::rollout::Samples;
use learning::{Framework, Network, PpoConfig, Precision};
use rand::SeedableRng;
use std::time::Instant;

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn median(mut times: Vec<f64>) -> f64 {
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, default: &str| args.get(i).cloned().unwrap_or_else(|| default.to_owned());
    let calls: usize = arg(2, "20").parse()?;
    let net = Network::<f32, Cpu>::new(&Cpu::seed_from_u64(0));
    let mut times = Vec::with_capacity(calls);
    match arg(0, "infer").as_str() {
        "infer" => {
            let b: usize = arg(1, "256").parse()?;
            let rows = Samples::synthetic(b, 10, 0).rows;
            let (frozen, mut ws) = (InferenceNet::new(&net, Framework::Maasa), Workspace::default());
            for _ in 0..calls {
                let t = Instant::now();
                std::hint::black_box(frozen.infer(&rows, &mut ws).values[0]);
                times.push(t.elapsed().as_secs_f64());
            }
            println!("inference, B = {b}: median {:.1} µs a call", median(times) * 1e6);
        }
        "ppo" => {
            let precision =
                arg(1, "f32").parse::<Precision>().ok().ok_or("precision: f32 or bf16")?.check()?;
            let samples = Samples::synthetic(2048, 10, 0);
            let cfg = PpoConfig { update_epochs: 1, minibatch_size: 2048, precision, ..PpoConfig::default() };
            for _ in 0..calls {
                let (mut n, mut opt) = (net.clone(), Adam::new(Default::default(), Some(0.5)));
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
                let t = Instant::now();
                update(&mut n, &mut opt, &mut None, Framework::Maasa, &samples, &cfg, &mut rng)?;
                times.push(t.elapsed().as_secs_f64());
            }
            println!("PPO step, 2,048 samples, {}: median {:.1} ms", precision.name(), median(times) * 1e3);
        }
        other => return Err(format!("unknown workload `{other}`: infer or ppo").into()),
    }
    Ok(())
}
