//! Learning end to end on a sector small enough to train in seconds.

use agents::{EnvConfig, HoldPolicy, Policy, RandomPolicy, RewardParams};
use eval::evaluate;
use learning::infer::InferenceNet;
use learning::{Framework, LearnedPolicy, PpoConfig, TrainConfig, Trainer};
use scenarios::Scenario;
use std::sync::Arc;

/// Two aircraft, one per route, entering together 25 nmi from a 90° crossing:
/// at equal speeds they reach it together and lose separation.
const DUEL: &str = r#"
name = "duel"
[traffic]
aircraft = 2
[[routes]]
id = "east"
waypoints = [{ lat = 41.0, lon = -93.55 }, { lat = 41.0, lon = -92.45 }]
[[routes]]
id = "north"
waypoints = [{ lat = 40.583, lon = -93.0 }, { lat = 41.417, lon = -93.0 }]
"#;

fn config(framework: Framework, episodes: u64) -> TrainConfig {
    TrainConfig {
        env: EnvConfig { reward_functions: RewardParams::first(1), ..EnvConfig::default() },
        ppo: PpoConfig { learning_rate: 1e-3, minibatch_size: 256, update_epochs: 4, ..PpoConfig::default() },
        episodes_per_update: 8,
        workers: 2,
        ..TrainConfig::new(framework, episodes, 1)
    }
}

#[test]
fn a_trained_policy_avoids_the_loss_that_hold_suffers() {
    let scenario = Scenario::from_toml(DUEL, "duel.toml").unwrap();
    let env = EnvConfig { reward_functions: RewardParams::first(1), ..EnvConfig::default() };
    let hold = evaluate(&scenario, &env, &|_| Box::new(HoldPolicy) as Box<dyn Policy>, 20, 99);
    assert_eq!(hold.score.mean, 0.0, "the duel must be a certain loss when nobody acts");
    let random = evaluate(&scenario, &env, &|_| Box::new(RandomPolicy) as Box<dyn Policy>, 20, 99);

    let mut trainer = Trainer::new(scenario.clone(), config(Framework::Maasa, 400)).unwrap();
    let start = std::time::Instant::now();
    while trainer.episode() < 400 {
        trainer.step().unwrap();
    }
    let net = Arc::new(InferenceNet::new(&trainer.nets()[0], Framework::Maasa));
    let learned = evaluate(
        &scenario,
        &env,
        &|m| Box::new(LearnedPolicy::new(net.clone(), m)) as Box<dyn Policy>,
        20,
        99,
    );
    assert!(
        learned.score.mean >= 1.6,
        "learned {:.2} (hold {:.2}, random {:.2}) after {:?}",
        learned.score.mean,
        hold.score.mean,
        random.score.mean,
        start.elapsed()
    );
    assert!(learned.score.mean > random.score.mean);
}
