//! The networks, their batching invariants, checkpoints and determinism.

use agents::{ObsRows, INTRUDER_FEATURES, OWNSHIP_FEATURES};
use dfdx::prelude::*;
use learning::batch::gather;
use learning::checkpoint;
use learning::infer::{InferenceNet, Workspace};
use learning::{
    Attention, CheckpointError, Framework, LearnedPolicy, Network, PpoConfig, TrainConfig, TrainError,
    Trainer,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scenarios::Scenario;

fn rows(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect()
}

/// Inference outputs, owned: (probs, values, intent).
struct Out {
    probs: Vec<[f32; 3]>,
    values: Vec<f32>,
    intent: Option<Vec<[f32; 3]>>,
}

fn infer(net: &Network<f32, Cpu>, framework: Framework, rows: &ObsRows) -> Out {
    let mut ws = Workspace::default();
    let o = InferenceNet::new(net, framework).infer(rows, &mut ws);
    Out { probs: o.probs.to_vec(), values: o.values.to_vec(), intent: o.intent.map(<[_]>::to_vec) }
}

/// Ownships `own[i]` with intruder rows `intr[i]`.
fn batch(own: &[&[f32]], intr: &[&[f32]]) -> ObsRows {
    let mut r = ObsRows::default();
    for (o, x) in own.iter().zip(intr) {
        r.push(o, x);
    }
    r
}

#[test]
fn frozen_inference_matches_the_taped_forward_pass() {
    let dev = Cpu::seed_from_u64(3);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let cases = [Framework::Maasa, Framework::D2mavA]
        .into_iter()
        .flat_map(|f| [Attention::Scaled, Attention::Authors].map(|a| (f, a)));
    for (framework, attention) in cases {
        let net = Network::<f32, Cpu>::new(&dev).with_attention(attention);
        let counts = [3usize, 0, 7, 1];
        let own: Vec<Vec<f32>> = counts.iter().map(|_| rows(&mut rng, OWNSHIP_FEATURES)).collect();
        let intr: Vec<Vec<f32>> = counts.iter().map(|&c| rows(&mut rng, c * INTRUDER_FEATURES)).collect();
        let rows = batch(&[&own[0], &own[1], &own[2], &own[3]], &[&intr[0], &intr[1], &intr[2], &intr[3]]);
        let frozen = infer(&net, framework, &rows);
        let taped = net.forward(&gather(&dev, &rows, &[0, 1, 2, 3]), framework, NoneTape);
        let probs = taped.logits.softmax::<Axis<1>>().as_vec();
        for (a, b) in frozen.probs.iter().flatten().zip(&probs) {
            assert!((a - b).abs() < 1e-6, "{framework:?} {attention:?}: probs {a} vs {b}");
        }
        for (a, b) in frozen.values.iter().zip(taped.value.as_vec()) {
            assert!((a - b).abs() < 1e-5, "{framework:?} {attention:?}: values {a} vs {b}");
        }
        assert_eq!(frozen.intent.is_some(), taped.intent.is_some());
        if let (Some(a), Some(b)) = (frozen.intent, taped.intent) {
            for (a, b) in a.iter().flatten().zip(b.softmax::<Axis<1>>().as_vec()) {
                assert!((a - b).abs() < 1e-6, "intent {a} vs {b}");
            }
        }
    }
}

#[test]
fn an_ownships_outputs_do_not_depend_on_the_rest_of_its_batch() {
    let dev = Cpu::seed_from_u64(0);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for framework in [Framework::Maasa, Framework::D2mavA] {
        let net = Network::<f32, Cpu>::new(&dev);
        let counts = [0usize, 2, 5, 9];
        let own: Vec<Vec<f32>> = counts.iter().map(|_| rows(&mut rng, OWNSHIP_FEATURES)).collect();
        let intr: Vec<Vec<f32>> = counts.iter().map(|&c| rows(&mut rng, c * INTRUDER_FEATURES)).collect();
        let (o, x): (Vec<&[f32]>, Vec<&[f32]>) = own.iter().zip(&intr).map(|(o, x)| (&o[..], &x[..])).unzip();
        let all = infer(&net, framework, &batch(&o, &x));
        let mut first_row = 0;
        for i in 0..4 {
            let alone = infer(&net, framework, &batch(&[&own[i]], &[&intr[i]]));
            for j in 0..3 {
                assert!((all.probs[i][j] - alone.probs[0][j]).abs() < 1e-5, "{framework:?} probs {i}");
            }
            assert!((all.values[i] - alone.values[0]).abs() < 1e-4, "{framework:?} value {i}");
            assert!(all.values[i].is_finite() && all.probs[i].iter().all(|p| p.is_finite()));
            if let (Some(ia), Some(ib)) = (&all.intent, &alone.intent) {
                assert_eq!(ib.len(), counts[i]);
                for s in 0..counts[i] {
                    for j in 0..3 {
                        assert!((ia[first_row + s][j] - ib[s][j]).abs() < 1e-5);
                    }
                }
            }
            first_row += counts[i];
        }
        assert_eq!(all.intent.is_some(), framework == Framework::Maasa);
    }
}

#[test]
fn an_ownship_alone_is_valid_input() {
    let dev = Cpu::seed_from_u64(0);
    let net = Network::<f32, Cpu>::new(&dev);
    let own = vec![0.1f32; OWNSHIP_FEATURES];
    let out = infer(&net, Framework::Maasa, &batch(&[&own], &[&[]]));
    assert!(out.values[0].is_finite());
    assert!((out.probs[0].iter().sum::<f32>() - 1.0).abs() < 1e-5);
}

fn tiny_config(workers: usize) -> TrainConfig {
    TrainConfig {
        ppo: PpoConfig { minibatch_size: 512, update_epochs: 1, ..PpoConfig::default() },
        episodes_per_update: 2,
        workers,
        ..TrainConfig::new(Framework::Maasa, 4, 5)
    }
}

fn scenario() -> Scenario {
    // Case B with 6 aircraft an episode: small and quick, with crossings.
    let mut s = Scenario::builtin("b").unwrap();
    s.traffic.aircraft = 6;
    s
}

fn probe(trainer: &Trainer) -> Vec<Vec<f32>> {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let own = rows(&mut rng, 2 * OWNSHIP_FEATURES);
    let intr = rows(&mut rng, 3 * INTRUDER_FEATURES);
    let input = batch(&[&own[..OWNSHIP_FEATURES], &own[OWNSHIP_FEATURES..]], &[&intr, &[]]);
    trainer
        .nets()
        .iter()
        .map(|n| {
            let o = infer(n, Framework::Maasa, &input);
            o.probs.iter().flatten().copied().chain(o.values).collect()
        })
        .collect()
}

#[test]
fn results_do_not_depend_on_the_number_of_threads() {
    // Two lockstep groups of two episodes: one worker plays both, or two one each;
    // the learner's kernels run on a pool of one thread or of two.
    let run = |workers: usize, threads: usize| {
        let config = TrainConfig { episodes_per_update: 4, lockstep: 2, ..tiny_config(workers) };
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut t = Trainer::new(scenario(), config).unwrap();
            let r = t.step().unwrap();
            (r.episodes, probe(&t))
        })
    };
    let reference = run(1, 1);
    assert_eq!(reference.0.len(), 4);
    assert_eq!(run(2, 1), reference);
    assert_eq!(run(2, 2), reference);
    assert_eq!(run(1, 2), reference);
}

#[test]
fn checkpoints_round_trip_bit_for_bit_and_resume_exactly() {
    let dir = std::env::temp_dir().join(format!("ckpt-{}", std::process::id()));
    let path = dir.join("checkpoint.safetensors");
    std::fs::create_dir_all(&dir).unwrap();
    let mut a = Trainer::new(scenario(), tiny_config(2)).unwrap();
    a.step().unwrap();
    std::fs::write(&path, a.checkpoint().unwrap()).unwrap();

    // Loaded as policies: the same outputs, bit for bit.
    let policies = LearnedPolicy::load_all(&path).unwrap();
    assert_eq!(policies.len(), 3);
    let ckpt = checkpoint::load(&path).unwrap();
    assert_eq!(ckpt.meta.episode, 2);

    // Resumed: the next update is the one the uninterrupted run makes.
    let mut b = Trainer::resume(scenario(), tiny_config(2), &path).unwrap();
    assert_eq!(probe(&a), probe(&b));
    let (ra, rb) = (a.step().unwrap(), b.step().unwrap());
    assert_eq!(ra.episodes, rb.episodes);
    assert_eq!(probe(&a), probe(&b));

    // A checkpoint of another framework is refused, naming the field.
    let other = TrainConfig { framework: Framework::D2mavA, ..tiny_config(2) };
    match Trainer::resume(scenario(), other, &path) {
        Err(TrainError::Checkpoint(CheckpointError::Mismatch { field, .. })) => {
            assert_eq!(field, "framework")
        }
        Err(e) => panic!("wrong error {e}"),
        Ok(_) => panic!("accepted a mismatched checkpoint"),
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn the_attention_form_is_saved_and_a_resume_with_another_is_refused() {
    let dir = std::env::temp_dir().join(format!("ckpt-attention-{}", std::process::id()));
    let path = dir.join("checkpoint.safetensors");
    std::fs::create_dir_all(&dir).unwrap();
    let authors = TrainConfig { attention: Attention::Authors, ..tiny_config(1) };
    let mut a = Trainer::new(scenario(), authors.clone()).unwrap();
    a.step().unwrap();
    std::fs::write(&path, a.checkpoint().unwrap()).unwrap();
    let meta = checkpoint::load(&path).unwrap().meta;
    assert_eq!(meta.attention, Attention::Authors);
    let b = Trainer::resume(scenario(), authors, &path).unwrap();
    assert_eq!(probe(&a), probe(&b));
    match Trainer::resume(scenario(), tiny_config(1), &path) {
        Err(TrainError::Checkpoint(CheckpointError::Mismatch { field, .. })) => {
            assert_eq!(field, "attention")
        }
        Err(e) => panic!("wrong error {e}"),
        Ok(_) => panic!("accepted a checkpoint of another attention"),
    }
    // The default is left out of the metadata: files written before the
    // option existed re-serialise to the bytes their checksum covers.
    let default = serde_json::to_value(checkpoint::Meta { attention: Attention::Scaled, ..meta }).unwrap();
    assert!(default.get("attention").is_none() && default.get("framework").is_some());
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bad_checkpoints_are_clear_errors_and_never_overwrite() {
    let dir = std::env::temp_dir().join(format!("ckpt-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("good.safetensors");
    let mut t = Trainer::new(scenario(), tiny_config(1)).unwrap();
    std::fs::write(&good, t.checkpoint().unwrap()).unwrap();
    let bytes = std::fs::read(&good).unwrap();

    let truncated = dir.join("truncated.safetensors");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let e = checkpoint::load(&truncated).err().unwrap();
    assert!(matches!(e, CheckpointError::Corrupt { .. }), "{e}");
    assert!(e.to_string().contains("truncated.safetensors"), "{e}");

    // One digit of the metadata's numbers changed (the file still parses): refused by the checksum.
    let key = bytes.windows(7).position(|w| w == b"updates").expect("the metadata counts updates");
    let at = key + bytes[key..].iter().position(u8::is_ascii_digit).expect("a number follows");
    let mut damaged = bytes.clone();
    damaged[at] = if damaged[at] == b'7' { b'8' } else { b'7' };
    let meta = dir.join("meta.safetensors");
    std::fs::write(&meta, &damaged).unwrap();
    let e = checkpoint::load(&meta).err().unwrap();
    assert!(e.to_string().contains("checksum") && e.to_string().contains("meta.safetensors"), "{e}");

    let garbage = dir.join("garbage.safetensors");
    std::fs::write(&garbage, b"not a checkpoint").unwrap();
    assert!(matches!(checkpoint::load(&garbage), Err(CheckpointError::Corrupt { .. })));
    let missing = dir.join("missing.safetensors");
    let e = checkpoint::load(&missing).err().unwrap();
    assert!(matches!(e, CheckpointError::Io { .. }) && e.to_string().contains("missing.safetensors"));

    // The good file is untouched by the failed loads, and no temporary file is left behind.
    assert_eq!(std::fs::read(&good).unwrap(), bytes);
    assert!(std::fs::read_dir(&dir).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .contains(".tmp")));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_non_finite_loss_stops_the_update() {
    let dev = Cpu::seed_from_u64(0);
    let mut net = Network::<f32, Cpu>::new(&dev);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let n = 8;
    let s = learning::rollout::Samples {
        rows: ObsRows {
            own: rows(&mut rng, n * OWNSHIP_FEATURES),
            intruders: vec![],
            offsets: vec![0; n + 1],
        },
        intruder_actions: vec![],
        actions: vec![1; n],
        teacher_actions: vec![],
        teacher_weights: vec![],
        logp: vec![-(3f32.ln()); n],
        values: vec![0.0; n],
        rewards: vec![0.0; n],
        advantages: vec![0.5; n],
        returns: vec![f32::NAN; n],
    };
    let mut opt = learning::params::Adam::new(Default::default(), Some(0.5));
    let before = probe_net(&net);
    let err = learning::ppo::update(
        &mut net,
        &mut opt,
        &mut None,
        Framework::Maasa,
        &s,
        &PpoConfig::default(),
        &mut rng,
    )
    .unwrap_err();
    assert_eq!(err.which, "value");
    assert_eq!(probe_net(&net), before, "no update is applied from a non-finite loss");
}

fn probe_net(net: &Network<f32, Cpu>) -> Vec<f32> {
    let own = vec![0.3f32; OWNSHIP_FEATURES];
    let o = infer(net, Framework::Maasa, &batch(&[&own], &[&[]]));
    o.probs.iter().flatten().copied().chain(o.values).collect()
}

#[test]
fn an_update_on_ownships_without_intruders_is_fine() {
    let dev = Cpu::seed_from_u64(0);
    for framework in [Framework::Maasa, Framework::D2mavA] {
        let mut net = Network::<f32, Cpu>::new(&dev);
        let mut opt = learning::params::Adam::new(Default::default(), Some(0.5));
        let samples = learning::rollout::Samples::synthetic(8, 0, 1);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let stats = learning::ppo::update(
            &mut net,
            &mut opt,
            &mut None,
            framework,
            &samples,
            &PpoConfig::default(),
            &mut rng,
        )
        .unwrap();
        assert_eq!(stats.intent_ce, 0.0);
        assert!(stats.policy_loss.is_finite() && stats.value_loss.is_finite());
    }
}

#[test]
fn the_reward_functions_keep_their_saved_name() {
    // Run files and checkpoints written before the rename say `models`: they must still read.
    let config = agents::EnvConfig { reward_functions: agents::RewardParams::first(2), ..Default::default() };
    let json = serde_json::to_value(&config).unwrap();
    assert_eq!(json["models"].as_array().map(Vec::len), Some(2), "{json}");
    assert!(json.get("reward_functions").is_none());
    let back: agents::EnvConfig = serde_json::from_value(json).unwrap();
    assert_eq!(back, config);
}

/// Weights saved by `encode_weights` (as a network trained elsewhere is)
/// load as they were given and fly as a policy; a missing, extra,
/// mis-shaped or non-finite tensor is refused, naming it.
#[test]
fn weights_from_elsewhere_encode_to_a_checkpoint_that_loads_them() {
    let dir = std::env::temp_dir().join(format!("learning-encode-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("trained.safetensors");
    let mut t = Trainer::new(scenario(), tiny_config(1)).unwrap();
    t.step().unwrap();
    std::fs::write(&path, t.checkpoint().unwrap()).unwrap();
    let trained = checkpoint::load(&path).unwrap();
    let bytes =
        checkpoint::encode_weights(Framework::Maasa, Attention::Scaled, "elsewhere", &trained.weights)
            .unwrap();
    let copy = dir.join("copy.safetensors");
    std::fs::write(&copy, bytes).unwrap();
    let loaded = checkpoint::load(&copy).unwrap();
    assert_eq!(loaded.weights, trained.weights);
    assert_eq!((loaded.meta.scenario.as_str(), loaded.meta.episode), ("elsewhere", 0));
    assert_eq!(LearnedPolicy::load_all(&copy).unwrap().len(), trained.weights.len());
    let refused = |w: &[learning::params::NamedValues]| {
        checkpoint::encode_weights(Framework::Maasa, Attention::Scaled, "x", w).err().unwrap().to_string()
    };
    let name = trained.weights[0].keys().next().unwrap().clone();
    let mut w = trained.weights.clone();
    w[0].remove(&name);
    assert!(refused(&w).contains(&format!("model 0 lacks or mis-shapes {name}")), "{}", refused(&w));
    let mut w = trained.weights.clone();
    w[0].get_mut(&name).unwrap().0.push(1);
    assert!(refused(&w).contains(&name));
    let mut w = trained.weights.clone();
    w[0].insert("nowhere.weight".into(), (vec![1], vec![0.0]));
    assert!(refused(&w).contains("no parameter `nowhere.weight`"));
    let mut w = trained.weights.clone();
    w[0].get_mut(&name).unwrap().1[2] = f32::NAN;
    assert!(refused(&w).contains(&format!("tensor {name} holds NaN at index 2")));
    assert!(refused(&[]).contains("0 models given"));
    std::fs::remove_dir_all(dir).ok();
}
