//! The PPO loss (the paper's eq. 4–9) against the same formulas written out
//! by hand in f64, on a batch of four samples whose ratios are set so that
//! the clip binds on some: what `ppo::update` reports for its one minibatch
//! is the loss at the weights before its step.
// Hand-built features and small test sizes: narrowing casts here are exact or intended.
#![allow(clippy::cast_possible_truncation)]

use dfdx::prelude::*;
use learning::infer::{InferenceNet, Workspace};
use learning::{Framework, Network, PpoConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn the_reported_loss_terms_are_the_formulas_by_hand() {
    let dev = Cpu::seed_from_u64(21);
    let net = Network::<f32, Cpu>::new(&dev);
    let mut s = learning::rollout::Samples::synthetic(4, 2, 22);
    let frozen = InferenceNet::new(&net, Framework::Maasa);
    let mut ws = Workspace::default();
    let out = frozen.infer(&s.rows, &mut ws);
    let (probs, values): (Vec<[f32; 3]>, Vec<f32>) = (out.probs.to_vec(), out.values.to_vec());
    let intent: Vec<[f32; 3]> = out.intent.unwrap().to_vec();

    // ln π_new − ln π_old per sample: ratios 1, e^0.1, e^−0.3, e^0.5.
    let shift = [0.0f64, 0.1, -0.3, 0.5];
    s.actions = vec![0, 1, 2, 1];
    s.logp = (0..4).map(|i| ((probs[i][s.actions[i] as usize] as f64).ln() - shift[i]) as f32).collect();
    s.advantages = vec![1.0, -2.0, 0.5, 3.0];
    s.returns = vec![0.5, -1.0, 2.0, 0.0];
    s.teacher_actions = vec![2, 0, 1, 2];
    let eps = 0.2;
    let cfg = PpoConfig {
        update_epochs: 1,
        minibatch_size: 4,
        clip_coef: eps as f32,
        clip_vloss: false,
        norm_adv: true,
        ..PpoConfig::default()
    };
    // One update of a copy of the starting weights on `s`: its reported terms.
    let update_once = |s: &learning::rollout::Samples| {
        let mut opt = learning::params::Adam::new(Default::default(), cfg.max_grad_norm);
        let cfg = PpoConfig { teacher_coef: 0.5, ..cfg };
        let mut net = net.clone();
        learning::ppo::update(
            &mut net,
            &mut opt,
            &mut None,
            Framework::Maasa,
            s,
            &cfg,
            &mut ChaCha8Rng::seed_from_u64(23),
        )
        .unwrap()
    };
    let stats = update_once(&s);
    assert_eq!(stats.minibatches, 1);

    // Advantages normalised with the unbiased standard deviation.
    let a: Vec<f64> = s.advantages.iter().map(|&a| a as f64).collect();
    let mean = a.iter().sum::<f64>() / 4.0;
    let std = (a.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 3.0).sqrt();
    let adv: Vec<f64> = a.iter().map(|x| (x - mean) / (std + 1e-8)).collect();
    let ratio: Vec<f64> = shift.iter().map(|d| d.exp()).collect();
    let surrogate = |i: usize| (ratio[i] * adv[i]).min(ratio[i].clamp(1.0 - eps, 1.0 + eps) * adv[i]);
    let policy_loss = -(0..4).map(surrogate).sum::<f64>() / 4.0;
    let value_loss = (0..4).map(|i| (values[i] as f64 - s.returns[i] as f64).powi(2)).sum::<f64>() / 4.0;
    let entropy =
        probs.iter().map(|p| -p.iter().map(|&q| q as f64 * (q as f64).ln()).sum::<f64>()).sum::<f64>() / 4.0;
    let labels: Vec<usize> = (0..4).flat_map(|i| s.intruder_labels(i).to_vec()).map(|l| l as usize).collect();
    let intent_ce =
        labels.iter().zip(&intent).map(|(&l, q)| -(q[l] as f64).ln()).sum::<f64>() / labels.len() as f64;
    let approx_kl = ratio.iter().map(|r| (r - 1.0) - r.ln()).sum::<f64>() / 4.0;
    let clip_frac = ratio.iter().filter(|r| (*r - 1.0).abs() > eps).count() as f64 / 4.0;
    let teacher_ce =
        (0..4).map(|i| -(probs[i][s.teacher_actions[i] as usize] as f64).ln()).sum::<f64>() / 4.0;

    // The clip binds on samples 2 and 3 (ratios 0.74 and 1.65, one with a
    // negative advantage after normalisation): the hand loss differs from the
    // unclipped one, so this checks the clipping, not just the mean.
    let unclipped = -(0..4).map(|i| ratio[i] * adv[i]).sum::<f64>() / 4.0;
    assert!((policy_loss - unclipped).abs() > 0.05, "{policy_loss} vs {unclipped}");
    for (what, got, want) in [
        ("policy loss", stats.policy_loss, policy_loss),
        ("value loss", stats.value_loss, value_loss),
        ("entropy", stats.entropy, entropy),
        ("intent cross entropy", stats.intent_ce, intent_ce),
        ("approximate KL", stats.approx_kl, approx_kl),
        ("clip fraction", stats.clip_frac, clip_frac),
        ("teacher cross entropy", stats.teacher_ce.expect("a teacher term"), teacher_ce),
    ] {
        assert!(
            (got as f64 - want).abs() <= 1e-4 * (1.0 + want.abs()),
            "{what}: update reports {got}, by hand {want}"
        );
    }

    // Weighted (a critical state weighs 4): the mean of w · (−ln π(a*)).
    let w = [1.0f32, 4.0, 1.0, 1.0];
    s.teacher_weights = w.to_vec();
    let weighted = update_once(&s).teacher_ce.expect("a teacher term");
    let by_hand =
        (0..4).map(|i| -f64::from(w[i]) * (probs[i][s.teacher_actions[i] as usize] as f64).ln()).sum::<f64>()
            / 4.0;
    assert!((f64::from(weighted) - by_hand).abs() <= 1e-4 * (1.0 + by_hand), "{weighted} against {by_hand}");
}

/// Kickstarting alone (no advantage, value or intent signal): updates pull
/// the policy towards the teacher's advisories, and a weight of 0 leaves
/// the update exactly as without teacher labels.
#[test]
fn the_teacher_term_pulls_the_policy_towards_the_teacher() {
    let dev = Cpu::seed_from_u64(31);
    let start = Network::<f32, Cpu>::new(&dev);
    let mut s = learning::rollout::Samples::synthetic(64, 3, 32);
    s.advantages.fill(0.0);
    s.teacher_actions = (0..64).map(|i| if i % 2 == 0 { 0 } else { 2 }).collect();
    let cfg = PpoConfig {
        update_epochs: 1,
        minibatch_size: 64,
        vf_coef: 0.0,
        ent_coef: 0.0,
        intent_coef: 0.0,
        ..PpoConfig::default()
    };
    let teacher_probability = |net: &Network<f32, Cpu>| {
        let mut ws = Workspace::default();
        let out = InferenceNet::new(net, Framework::Maasa).infer(&s.rows, &mut ws).probs.to_vec();
        out.iter().zip(&s.teacher_actions).map(|(p, &a)| p[a as usize] as f64).sum::<f64>() / 64.0
    };
    let train = |coef: f32, samples: &learning::rollout::Samples| {
        let mut net = start.clone();
        let mut opt = learning::params::Adam::new(Default::default(), cfg.max_grad_norm);
        let mut rng = ChaCha8Rng::seed_from_u64(33);
        let mut last = None;
        for _ in 0..30 {
            last = learning::ppo::update(
                &mut net,
                &mut opt,
                &mut None,
                Framework::Maasa,
                samples,
                &PpoConfig { teacher_coef: coef, ..cfg },
                &mut rng,
            )
            .unwrap()
            .teacher_ce;
        }
        (net, last)
    };
    let before = teacher_probability(&start);
    let (taught, ce) = train(1.0, &s);
    let after = teacher_probability(&taught);
    assert!(after > before + 0.3, "teacher's advisories' mean probability {before} -> {after}");
    assert!(ce.is_some_and(|ce| ce < 1.0), "{ce:?}");

    let (off, ce) = train(0.0, &s);
    assert_eq!(ce, None);
    let mut unlabelled = s.clone();
    unlabelled.teacher_actions.clear();
    let (plain, _) = train(0.0, &unlabelled);
    let outputs = |net: &Network<f32, Cpu>| {
        let mut ws = Workspace::default();
        let out = InferenceNet::new(net, Framework::Maasa).infer(&s.rows, &mut ws);
        (out.probs.to_vec(), out.values.to_vec())
    };
    assert_eq!(outputs(&off), outputs(&plain));
}
