//! Debug: training progress on the duel sector.
#![allow(missing_docs, clippy::print_stdout)]
use agents::{EnvConfig, RewardParams};
use learning::{Framework, PpoConfig, TrainConfig, Trainer};
use scenarios::Scenario;

fn main() {
    let text = std::fs::read_to_string(std::env::args().nth(1).unwrap()).unwrap();
    let lr: f64 = std::env::args().nth(2).map_or(1e-3, |s| s.parse().unwrap());
    let episodes: u64 = std::env::args().nth(3).map_or(800, |s| s.parse().unwrap());
    let scenario = Scenario::from_toml(&text, "duel").unwrap();
    let config = TrainConfig {
        env: EnvConfig { models: RewardParams::first(1), ..EnvConfig::default() },
        ppo: PpoConfig { learning_rate: lr, minibatch_size: 256, update_epochs: 4, ..PpoConfig::default() },
        episodes_per_update: 8,
        workers: 2,
        ..TrainConfig::new(Framework::Maasa, episodes, 1)
    };
    let mut t = Trainer::new(scenario, config).unwrap();
    while t.episode() < episodes {
        let r = t.step().unwrap();
        let score: f64 = r.episodes.iter().map(|e| e.1.score as f64).sum::<f64>() / r.episodes.len() as f64;
        let s = r.stats[0];
        println!(
            "ep {:5} score {:.2} rew {:.4} pl {:.4} vl {:.4} ce {:.3} ent {:.3} kl {:.4} clip {:.2} ev {:.2} gn {:.2} n {}",
            t.episode(), score, r.episodes[0].1.mean_reward[0].unwrap_or(f64::NAN), s.policy_loss, s.value_loss, s.intent_ce, s.entropy, s.approx_kl, s.clip_frac, s.explained_variance, s.grad_norm, s.samples
        );
    }
}
