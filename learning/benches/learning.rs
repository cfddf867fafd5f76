//! Learning speed: batched inference decisions per second (K = 10 intruders)
//! at B = 1, 32, 256; one PPO training step on 2,048 samples; end-to-end
//! training throughput on case A (agent-steps per second, learning included).
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use dfdx::prelude::*;
use learning::infer::{InferenceNet, Workspace};
use learning::params::Adam;
use learning::ppo::update;
use learning::rollout::Samples;
use learning::{Framework, Network, PpoConfig, TrainConfig, Trainer};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use scenarios::Scenario;
use std::time::Duration;

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

const K: usize = 10;

fn bench(c: &mut Criterion) {
    let dev = Cpu::seed_from_u64(0);
    let net = Network::<f32, Cpu>::new(&dev);
    let mut g = c.benchmark_group("inference");
    for b in [1usize, 32, 256] {
        let rows = Samples::synthetic(b, K, 0).rows;
        let (frozen, mut ws) = (InferenceNet::new(&net, Framework::Maasa), Workspace::default());
        g.throughput(Throughput::Elements(b as u64));
        g.bench_function(format!("maasa_b{b}_k{K}"), |bench| {
            bench.iter(|| frozen.infer(&rows, &mut ws).values[0])
        });
    }
    g.finish();

    let mut g = c.benchmark_group("training");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    let s = Samples::synthetic(2048, K, 0);
    let cfg = PpoConfig { update_epochs: 1, minibatch_size: 2048, ..PpoConfig::default() };
    g.throughput(Throughput::Elements(2048));
    g.bench_function("ppo_step_2048_k10", |bench| {
        bench.iter_batched(
            || (net.clone(), Adam::new(Default::default(), Some(0.5)), ChaCha8Rng::seed_from_u64(1)),
            |(mut n, mut opt, mut rng)| {
                update(&mut n, &mut opt, &mut None, Framework::Maasa, &s, &cfg, &mut rng).unwrap()
            },
            BatchSize::LargeInput,
        )
    });

    // End to end on case A, rollouts and learning: one update of 2 episodes
    // on 2 workers (the plain-dfdx baseline's setting), and the trainer's
    // defaults (4 episodes, 2 in lockstep per worker).
    let defaults = TrainConfig::new(Framework::Maasa, 1_000_000, 3);
    for (name, config) in [
        ("case_a_update_2_episodes", TrainConfig { episodes_per_update: 2, lockstep: 1, ..defaults.clone() }),
        ("case_a_update_4_episodes_lockstep_2", defaults),
    ] {
        let mut trainer = Trainer::new(Scenario::builtin("a").unwrap(), config.clone()).unwrap();
        let steps: usize = trainer.step().unwrap().episodes.iter().map(|e| e.1.agent_steps).sum();
        g.throughput(Throughput::Elements(steps as u64));
        g.bench_function(name, |bench| {
            bench.iter_batched(
                || Trainer::new(Scenario::builtin("a").unwrap(), config.clone()).unwrap(),
                |mut t| t.step().unwrap(),
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
