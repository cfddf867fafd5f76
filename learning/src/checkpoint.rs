//! Checkpoints: one safetensors file holding every model's weights and Adam
//! moments, with a JSON metadata entry (`maasa`) for the framework, reward
//! functions, episode and update counters and the learner's RNG state.
//! Tensors are named `model{m}.{param}`, `model{m}.adam_m1.{param}` and
//! `model{m}.adam_m2.{param}`. A checkpoint is encoded to bytes here and
//! written by the caller (`cargo xtask` writes every file atomically, so a
//! crash never leaves a torn checkpoint in place of a good one). A CRC-32 in the metadata covers the metadata's values and every tensor
//! (format 3; format 2 covered the tensors only, format 1 nothing): a
//! damaged file is refused, naming it.

use crate::arch::Framework;
use crate::ops::Attention;
use crate::params::{export, import, Adam, CpuNet, NamedValues};
use agents::RewardParams;
use rand_chacha::ChaCha8Rng;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The metadata key.
const META_KEY: &str = "maasa";
/// Bumped when the layout changes (3: the checksum covers the metadata too).
pub const FORMAT_VERSION: u32 = 3;

/// A checkpoint that cannot be written or used.
#[derive(Debug, Error)]
pub enum CheckpointError {
    /// Reading or writing failed.
    #[error("checkpoint {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The weights could not be encoded.
    #[error("cannot encode a checkpoint: {0}")]
    Encode(String),
    /// The file is not a valid checkpoint (truncated, corrupt, wrong format).
    #[error("checkpoint {path} is not a valid checkpoint: {reason}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A valid checkpoint of a different run.
    #[error(
        "checkpoint {path} does not match this run: `{field}` is {found} in the file but {expected} here"
    )]
    Mismatch {
        /// The file.
        path: PathBuf,
        /// Which setting.
        field: &'static str,
        /// This run's value.
        expected: String,
        /// The file's value.
        found: String,
    },
}

/// Everything but the tensors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Meta {
    /// [`FORMAT_VERSION`].
    pub format: u32,
    /// MAASA or D2MAV-A.
    pub framework: Framework,
    /// The networks' attention; left out when the default, so that files
    /// written before it existed keep their checksum and load as before.
    #[serde(default, skip_serializing_if = "Attention::is_default")]
    pub attention: Attention,
    /// The reward functions, one per model (saved as `models`).
    #[serde(rename = "models")]
    pub reward_functions: Vec<RewardParams>,
    /// Scenario name it was trained on.
    pub scenario: String,
    /// Training episodes played.
    pub episode: u64,
    /// PPO updates done.
    pub updates: u64,
    /// Adam step count per model.
    pub adam_steps: Vec<i32>,
    /// The learner's random generator.
    pub rng: ChaCha8Rng,
}

/// A loaded checkpoint.
pub struct Checkpoint {
    /// Its metadata.
    pub meta: Meta,
    /// Weights per model.
    pub weights: Vec<NamedValues>,
    /// Adam first and second moments per model.
    pub moments: Vec<(NamedValues, NamedValues)>,
}

fn add(tensors: &mut Vec<(String, Vec<usize>, Vec<u8>)>, prefix: &str, values: &NamedValues) {
    for (name, (shape, v)) in values {
        tensors.push((
            format!("{prefix}.{name}"),
            shape.clone(),
            v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        ));
    }
}

/// The metadata field of the tensors' checksum.
const CHECKSUM_KEY: &str = "crc32";

/// CRC-32, as hex, of the metadata's canonical JSON (format 3 on; `None`
/// for format 2) and of every tensor's name and bytes, in name order.
fn checksum<'a>(meta: Option<&Meta>, tensors: impl Iterator<Item = (&'a str, &'a [u8])>) -> String {
    let mut all: Vec<(&str, &[u8])> = tensors.collect();
    all.sort_unstable_by_key(|t| t.0);
    let mut h = crc32fast::Hasher::new();
    if let Some(meta) = meta {
        // Re-serialised from the parsed values: a damaged number changes them.
        h.update(serde_json::to_string(meta).expect("metadata serialises").as_bytes());
    }
    for (name, data) in all {
        h.update(name.as_bytes());
        h.update(data);
    }
    format!("{:08x}", h.finalize())
}

/// A checkpoint's file bytes.
pub fn encode(meta: &Meta, nets: &mut [CpuNet], opts: &mut [Adam]) -> Result<Vec<u8>, CheckpointError> {
    let mut tensors = Vec::new();
    for (m, (net, opt)) in nets.iter_mut().zip(opts.iter_mut()).enumerate() {
        add(&mut tensors, &format!("model{m}"), &export(net));
        let (_, m1, m2) = opt.export(net);
        add(&mut tensors, &format!("model{m}.adam_m1"), &m1);
        add(&mut tensors, &format!("model{m}.adam_m2"), &m2);
    }
    let views: Vec<(String, TensorView<'_>)> = tensors
        .iter()
        .map(|(n, shape, data)| {
            (n.clone(), TensorView::new(Dtype::F32, shape.clone(), data).expect("sizes match"))
        })
        .collect();
    // One metadata entry (safetensors keeps them in a HashMap, whose order
    // would change the file's bytes from run to run): the meta JSON with the
    // checksum as one more field.
    let mut json = serde_json::to_value(meta).expect("metadata serialises");
    let sum = checksum(Some(meta), tensors.iter().map(|(n, _, data)| (n.as_str(), data.as_slice())));
    json[CHECKSUM_KEY] = serde_json::Value::String(sum);
    let metadata = Some(HashMap::from([(META_KEY.to_owned(), json.to_string())]));
    safetensors::serialize(views, &metadata).map_err(|e| CheckpointError::Encode(e.to_string()))
}

/// The file bytes of a checkpoint of networks trained elsewhere (PyTorch,
/// through the Python binding): `weights` one map a model, named and shaped
/// as [`load`] gives them (`NAME.weight`, `NAME.bias`), of `framework` with
/// `attention`, for the first `weights.len()` reward functions of Table III,
/// "trained on" `scenario`. Its counters are 0 and its Adam moments zero:
/// `eval` flies it, a training resumed from it starts Adam afresh. A
/// missing, extra, mis-shaped or non-finite tensor is refused, naming it.
pub fn encode_weights(
    framework: Framework,
    attention: Attention,
    scenario: &str,
    weights: &[NamedValues],
) -> Result<Vec<u8>, CheckpointError> {
    let bad = |reason: String| CheckpointError::Encode(reason);
    let all = RewardParams::TABLE_III.len();
    if !(1..=all).contains(&weights.len()) {
        return Err(bad(format!(
            "{} models given: 1 to {all} (the reward functions of Table III)",
            weights.len()
        )));
    }
    let dev = dfdx::tensor::Cpu::default();
    let mut nets = Vec::with_capacity(weights.len());
    for (m, w) in weights.iter().enumerate() {
        let mut net: CpuNet = crate::net::Network::new(&dev).with_attention(attention);
        let expected = export(&mut net);
        if let Some(extra) = w.keys().find(|k| !expected.contains_key(*k)) {
            return Err(bad(format!("model {m}: no parameter `{extra}` in this network")));
        }
        if let Some((name, i)) =
            w.iter().find_map(|(n, (_, v))| v.iter().position(|x| !x.is_finite()).map(|i| (n, i)))
        {
            return Err(bad(format!("model {m}: tensor {name} holds {} at index {i}", w[name].1[i])));
        }
        let missing = import(&mut net, w);
        if !missing.is_empty() {
            return Err(bad(format!("model {m} lacks or mis-shapes {}", missing.join(", "))));
        }
        nets.push(net);
    }
    let mut opts: Vec<Adam> = nets.iter().map(|_| Adam::new(Default::default(), None)).collect();
    let meta = Meta {
        format: FORMAT_VERSION,
        framework,
        attention,
        reward_functions: RewardParams::first(weights.len()),
        scenario: scenario.to_owned(),
        episode: 0,
        updates: 0,
        adam_steps: vec![0; weights.len()],
        rng: rand::SeedableRng::seed_from_u64(0),
    };
    encode(&meta, &mut nets, &mut opts)
}

/// Reads and checks a checkpoint.
pub fn load(path: &Path) -> Result<Checkpoint, CheckpointError> {
    let bytes =
        std::fs::read(path).map_err(|source| CheckpointError::Io { path: path.to_owned(), source })?;
    let corrupt = |reason: String| CheckpointError::Corrupt { path: path.to_owned(), reason };
    let (_, header) = SafeTensors::read_metadata(&bytes).map_err(|e| corrupt(format!("{e:?}")))?;
    let tensors = SafeTensors::deserialize(&bytes).map_err(|e| corrupt(format!("{e:?}")))?;
    let json = header
        .metadata()
        .as_ref()
        .and_then(|m| m.get(META_KEY))
        .ok_or_else(|| corrupt(format!("no `{META_KEY}` metadata")))?;
    let mut value: serde_json::Value =
        serde_json::from_str(json).map_err(|e| corrupt(format!("metadata: {e}")))?;
    let stored = value.as_object_mut().and_then(|o| o.remove(CHECKSUM_KEY));
    let meta: Meta = serde_json::from_value(value).map_err(|e| corrupt(format!("metadata: {e}")))?;
    // Format 1 (before checksums) still loads; 2 must carry its checksum.
    if !(1..=FORMAT_VERSION).contains(&meta.format) {
        return Err(corrupt(format!(
            "format version {} (this build reads 1 to {FORMAT_VERSION})",
            meta.format
        )));
    }
    if meta.format >= 2 {
        let stored = stored.and_then(|v| v.as_str().map(str::to_owned));
        let stored = stored.ok_or_else(|| corrupt(format!("metadata has no `{CHECKSUM_KEY}` field")))?;
        let covered = (meta.format >= 3).then_some(&meta);
        let found = checksum(covered, tensors.tensors().iter().map(|(n, v)| (n.as_str(), v.data())));
        if *stored != found {
            let what = if covered.is_some() { "metadata and tensor" } else { "tensor" };
            return Err(corrupt(format!(
                "{what} data checksum {found} does not match the stored {stored}: the file is damaged"
            )));
        }
    }
    let models = meta.reward_functions.len();
    if models == 0 {
        return Err(corrupt("the metadata lists no model".into()));
    }
    if meta.adam_steps.len() != models {
        return Err(corrupt(format!(
            "metadata field adam_steps has {} entries for {models} models",
            meta.adam_steps.len()
        )));
    }
    let mut weights = vec![NamedValues::new(); models];
    let mut moments = vec![(NamedValues::new(), NamedValues::new()); models];
    for (name, view) in tensors.tensors() {
        if view.dtype() != Dtype::F32 {
            return Err(corrupt(format!("tensor {name} is {:?}, expected F32", view.dtype())));
        }
        let values: Vec<f32> =
            view.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        // Weights and moments are finite by construction: a NaN or an
        // infinity is damage (or a diverged run), not something to act on.
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(corrupt(format!("tensor {name} holds {} at index {i}", values[i])));
        }
        let entry = (view.shape().to_vec(), values);
        let rest = name.strip_prefix("model").ok_or_else(|| corrupt(format!("unexpected tensor {name}")))?;
        let (m, param) = rest.split_once('.').ok_or_else(|| corrupt(format!("unexpected tensor {name}")))?;
        let m: usize = m.parse().map_err(|_| corrupt(format!("unexpected tensor {name}")))?;
        if m >= models {
            return Err(corrupt(format!("tensor {name} for a model the metadata does not list")));
        }
        if let Some(p) = param.strip_prefix("adam_m1.") {
            moments[m].0.insert(p.to_owned(), entry);
        } else if let Some(p) = param.strip_prefix("adam_m2.") {
            moments[m].1.insert(p.to_owned(), entry);
        } else {
            weights[m].insert(param.to_owned(), entry);
        }
    }
    Ok(Checkpoint { meta, weights, moments })
}

impl Checkpoint {
    /// Sets `net` to model `m`'s weights.
    pub fn restore_net(&self, m: usize, net: &mut CpuNet, path: &Path) -> Result<(), CheckpointError> {
        let missing = import(net, &self.weights[m]);
        if missing.is_empty() {
            Ok(())
        } else {
            Err(CheckpointError::Corrupt {
                path: path.to_owned(),
                reason: format!("model {m} lacks or mis-shapes {}", missing.join(", ")),
            })
        }
    }

    /// Sets `opt` to model `m`'s Adam state.
    pub fn restore_adam(
        &self,
        m: usize,
        net: &mut CpuNet,
        opt: &mut Adam,
        path: &Path,
    ) -> Result<(), CheckpointError> {
        let (m1, m2) = &self.moments[m];
        let missing = opt.import(net, self.meta.adam_steps[m], m1, m2);
        if missing.is_empty() {
            Ok(())
        } else {
            Err(CheckpointError::Corrupt {
                path: path.to_owned(),
                reason: format!("model {m} optimiser state lacks {}", missing.join(", ")),
            })
        }
    }
}
