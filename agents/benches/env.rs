//! Environment throughput in agent-steps per second: one agent observed,
//! rewarded and advanced one decision step (observation encoding + rewards +
//! simulator step), with the Random policy, on case study D.
#![allow(missing_docs)]

use agents::{Decisions, Env, EnvConfig, Policy, RandomPolicy, RulePolicy};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use scenarios::Scenario;

/// Plays one episode; returns the agent-steps taken.
fn episode(
    env: &mut Env,
    decisions: &mut Decisions,
    policy: &mut dyn Policy,
    rng: &mut ChaCha8Rng,
    seed: u64,
) -> u64 {
    env.reset(seed);
    let mut steps = 0;
    while !env.is_done() {
        let obs = env.observation();
        decisions.resize_for(obs);
        let norm = *env.normalisation();
        for (g, batch) in obs.groups.iter().enumerate() {
            policy.act(batch, &norm, rng, &mut decisions.actions[g], None);
        }
        steps += obs.agents() as u64;
        env.step(decisions).unwrap();
    }
    steps
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("agent_steps");
    for (name, policy) in [("a", "random"), ("d", "random"), ("d", "rule")] {
        let scenario = Scenario::builtin(name).unwrap();
        let mut p: Box<dyn Policy> = match policy {
            "random" => Box::new(RandomPolicy),
            _ => Box::new(RulePolicy::new(scenario.performance.speed_initial)),
        };
        let mut env = Env::new(scenario, EnvConfig::default()).unwrap();
        let (mut d, mut rng) = (Decisions::default(), ChaCha8Rng::seed_from_u64(0));
        let per_episode = episode(&mut env, &mut d, p.as_mut(), &mut rng, 1);
        g.throughput(Throughput::Elements(per_episode));
        g.bench_function(format!("{policy}_case_{name}"), |b| {
            b.iter(|| {
                let mut rng = ChaCha8Rng::seed_from_u64(0);
                episode(&mut env, &mut d, p.as_mut(), &mut rng, 1)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
