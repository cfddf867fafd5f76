//! `maasa_env._core.Policy`: a policy trained by `cargo xtask train`,
//! loaded from its run folder or a checkpoint, acting on batches of the
//! observations [`crate::VecEnv`] lays out.
//!
//! It runs the same frozen network as `cargo xtask eval`
//! ([`learning::run_folder::policies`], [`learning::infer::InferenceNet`]):
//! on the same rows it gives the same distributions bit for bit, so a
//! greedy loaded policy flown by `evaluate` as a callable scores what the
//! run folder scores.

use crate::value_error;
use agents::{ObsRows, INTRUDER_FEATURES, OWNSHIP_FEATURES};
use learning::infer::{InferenceNet, Workspace};
use learning::run_folder::{trained_env, weights_file, PolicyError};
use learning::{LearnedPolicy, Precision};
use ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;
use rand::{rngs::StdRng, SeedableRng};
use std::path::Path;
use std::sync::Arc;

/// What `act` returns: actions `(B,)`, their distributions `(B, 3)` and,
/// for MAASA, the intent predicted for each intruder row `(B, K, 3)`.
type Acted<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray2<f32>>, Option<Bound<'py, PyArray3<f32>>>);

/// A trained policy: one frozen network per model (reward function).
#[pyclass(module = "maasa_env._core", name = "Policy")]
pub struct TrainedPolicy {
    nets: Vec<Arc<InferenceNet>>,
    weights: String,
    intruders: Option<String>,
    max_intruders: Option<usize>,
    rows: ObsRows,
    ws: Workspace,
    /// Draws the sampled (non-greedy) advisories.
    rng: StdRng,
}

impl TrainedPolicy {
    /// Its greedy policies, one per model, for `eval::evaluate`: the
    /// networks themselves, not a Python callable, so an evaluation runs
    /// without the GIL on every thread, as `cargo xtask eval --greedy`.
    pub fn greedy_factory(&self, models: usize) -> PyResult<learning::run_folder::Factory> {
        if self.nets.len() != models {
            return Err(value_error(format!(
                "{} holds {} models; pass models = {}",
                self.weights,
                self.nets.len(),
                self.nets.len()
            )));
        }
        let policies: Vec<LearnedPolicy> = self
            .nets
            .iter()
            .enumerate()
            .map(|(m, net)| {
                let mut p = LearnedPolicy::new(net.clone(), m);
                p.greedy = true;
                p
            })
            .collect();
        Ok(Box::new(move |m| Box::new(policies[m].clone())))
    }

    /// The weights file it was loaded from.
    pub fn weights_path(&self) -> &str {
        &self.weights
    }
}

#[pymethods]
impl TrainedPolicy {
    /// The policy `path` names: a run folder (its best weights, as `eval`
    /// tests them; its latest checkpoint when it kept no best) or a
    /// checkpoint file, its network run in `precision` (`"f32"`, or
    /// `"bf16"` where the CPU has it); `seed` seeds the sampled advisories.
    #[staticmethod]
    #[pyo3(signature = (path, precision="f32", seed=0))]
    fn load(path: &str, precision: &str, seed: u64) -> PyResult<Self> {
        let precision = precision
            .parse::<Precision>()
            .ok()
            .ok_or_else(|| value_error(format!("unknown precision `{precision}`: expected f32 or bf16")))?;
        let dir = Path::new(path);
        if !dir.exists() {
            return Err(value_error(format!("{path}: no such run folder or checkpoint file")));
        }
        let file = weights_file(dir);
        let nets = LearnedPolicy::load_all(&file)
            .map_err(|e| value_error(PolicyError::from(e)))?
            .into_iter()
            .map(|p| p.with_precision(precision).map(|p| Arc::new(p.network().clone())))
            .collect::<Result<Vec<_>, _>>()
            .map_err(value_error)?;
        let trained = trained_env(dir).map_err(value_error)?;
        Ok(Self {
            nets,
            weights: file.display().to_string(),
            intruders: trained.as_ref().map(|e| e.intruders.name().to_owned()),
            max_intruders: trained.map(|e| e.max_intruders),
            rows: ObsRows::default(),
            ws: Workspace::default(),
            rng: StdRng::seed_from_u64(seed),
        })
    }

    /// Number of models (reward functions): `model` of `act` is below it.
    #[getter]
    fn models(&self) -> usize {
        self.nets.len()
    }

    /// `"maasa"` (with the intent head) or `"d2mav-a"`.
    #[getter]
    fn framework(&self) -> &'static str {
        self.nets[0].framework().name()
    }

    /// The weights file it was loaded from.
    #[getter]
    fn weights(&self) -> &str {
        &self.weights
    }

    /// The intruder rule it was trained with (a run folder's), for a
    /// `VecEnv` that shows it what it saw; `None` for a bare checkpoint.
    #[getter]
    fn intruders(&self) -> Option<&str> {
        self.intruders.as_deref()
    }

    /// The intruder cap it was trained with (a run folder's); `None` for a
    /// bare checkpoint.
    #[getter]
    fn max_intruders(&self) -> Option<usize> {
        self.max_intruders
    }

    /// Advisories for `B` agents of model `model`: `own` `(B, 8)`,
    /// `intruders` `(B, K, 10)` and `mask` `(B, K)` as `VecEnv` lays them out
    /// (the rows `mask` marks are read, in order). Returns `(actions,
    /// probs, intent)`: the most likely advisory (or one drawn from the
    /// distribution unless `greedy`), the distributions, and MAASA's
    /// predicted distribution of each intruder's action (zero at padding;
    /// `None` for D2MAV-A). The GIL is released while the network runs.
    #[pyo3(signature = (model, own, intruders, mask, greedy=true))]
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        model: usize,
        own: PyReadonlyArray2<'py, f32>,
        intruders: PyReadonlyArray3<'py, f32>,
        mask: PyReadonlyArray2<'py, bool>,
        greedy: bool,
    ) -> PyResult<Acted<'py>> {
        let out = self.run(py, model, &own, &intruders, &mask)?;
        let rng = &mut self.rng;
        let actions: Array1<i64> = out
            .probs
            .rows()
            .into_iter()
            .map(|p| {
                let p = [p[0], p[1], p[2]];
                let a = if greedy {
                    (0..3).max_by(|&x, &y| p[x].total_cmp(&p[y])).expect("three actions")
                } else {
                    learning::rollout::sample(&p, rng)
                };
                a as i64
            })
            .collect();
        Ok((actions.into_pyarray(py), out.probs.into_pyarray(py), out.intent.map(|a| a.into_pyarray(py))))
    }

    /// The network's outputs on the same arrays as `act`: `(probs, value,
    /// intent)`, the distributions `(B, 3)`, the state values `(B,)` and
    /// MAASA's intent distributions `(B, K, 3)` (`None` for D2MAV-A), to
    /// check another runtime against (`maasa_env.network`).
    fn forward<'py>(
        &mut self,
        py: Python<'py>,
        model: usize,
        own: PyReadonlyArray2<'py, f32>,
        intruders: PyReadonlyArray3<'py, f32>,
        mask: PyReadonlyArray2<'py, bool>,
    ) -> PyResult<Forwarded<'py>> {
        let out = self.run(py, model, &own, &intruders, &mask)?;
        Ok((out.probs.into_pyarray(py), out.values.into_pyarray(py), out.intent.map(|a| a.into_pyarray(py))))
    }
}

/// What `forward` returns: distributions `(B, 3)`, values `(B,)` and,
/// for MAASA, intent `(B, K, 3)`.
type Forwarded<'py> =
    (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<f32>>, Option<Bound<'py, PyArray3<f32>>>);

/// The network's outputs on one batch, in `VecEnv`'s layout.
struct Outputs {
    probs: Array2<f32>,
    values: Array1<f32>,
    intent: Option<Array3<f32>>,
}

impl TrainedPolicy {
    /// Checks the arrays, packs the rows `mask` marks as `eval` packs them
    /// and runs model `model`'s network on them without the GIL.
    fn run(
        &mut self,
        py: Python<'_>,
        model: usize,
        own: &PyReadonlyArray2<'_, f32>,
        intruders: &PyReadonlyArray3<'_, f32>,
        mask: &PyReadonlyArray2<'_, bool>,
    ) -> PyResult<Outputs> {
        let (own, intruders, mask) = (own.as_array(), intruders.as_array(), mask.as_array());
        let (b, k) = (own.nrows(), intruders.shape()[1]);
        if model >= self.nets.len() {
            return Err(value_error(format!(
                "model {model}: this policy has models 0 to {}",
                self.nets.len() - 1
            )));
        }
        if own.ncols() != OWNSHIP_FEATURES {
            return Err(value_error(format!("own has {} columns: expected {OWNSHIP_FEATURES}", own.ncols())));
        }
        if intruders.shape() != [b, k, INTRUDER_FEATURES] {
            return Err(value_error(format!(
                "intruders has shape {:?}: expected ({b}, K, {INTRUDER_FEATURES}) for {b} agents",
                intruders.shape()
            )));
        }
        if mask.shape() != [b, k] {
            return Err(value_error(format!("mask has shape {:?}: expected ({b}, {k})", mask.shape())));
        }
        if own.iter().chain(intruders.iter()).any(|x| !x.is_finite()) {
            return Err(value_error("own and intruders must be finite"));
        }
        let net = &self.nets[model];
        let mut out = Outputs {
            probs: Array2::zeros((b, 3)),
            values: Array1::zeros(b),
            intent: net.framework().has_intent().then(|| Array3::zeros((b, k, 3))),
        };
        let (rows, ws) = (&mut self.rows, &mut self.ws);
        py.detach(|| {
            rows.clear();
            let mut real = Vec::with_capacity(k * INTRUDER_FEATURES);
            for i in 0..b {
                real.clear();
                (0..k)
                    .filter(|&j| mask[(i, j)])
                    .for_each(|j| real.extend(intruders.slice(ndarray::s![i, j, ..])));
                let mut o = [0.0; OWNSHIP_FEATURES];
                o.iter_mut().zip(own.row(i)).for_each(|(o, &x)| *o = x);
                rows.push(&o, &real);
            }
            if b == 0 {
                return;
            }
            let inferred = net.infer(rows, ws);
            for (i, p) in inferred.probs.iter().enumerate() {
                out.probs.row_mut(i).iter_mut().zip(p).for_each(|(o, &x)| *o = x);
            }
            out.values.iter_mut().zip(inferred.values).for_each(|(o, &x)| *o = x);
            if let (Some(dst), Some(src)) = (out.intent.as_mut(), inferred.intent) {
                let mut src = src.iter();
                for i in 0..b {
                    for j in (0..k).filter(|&j| mask[(i, j)]) {
                        let p = src.next().expect("one prediction per intruder row");
                        dst.slice_mut(ndarray::s![i, j, ..]).iter_mut().zip(p).for_each(|(o, &x)| *o = x);
                    }
                }
            }
        });
        Ok(out)
    }
}
