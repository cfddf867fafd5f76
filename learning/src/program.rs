//! The network as data: its layers and its forward pass written out as a
//! list of steps over named layers ([`NetworkProgram`]), for another
//! runtime to run and to be checked against this one (the Python binding's
//! NumPy and PyTorch networks, `python/maasa_env/network.py`).
//!
//! The steps are recorded from the forward pass itself (`forward.rs`),
//! run on a pass that computes nothing and writes down what it is asked:
//! there is no second description to drift from the first. With `x` the
//! rows a step reads and a layer `L` mapping `x` to `x·W_Lᵀ + b_L` (`W_L` is
//! `outputs × inputs`, as a checkpoint stores `L.weight`; `b_L` is `L.bias`,
//! zero for a layer without one):
//!
//! | step | computes |
//! |---|---|
//! | `input` | the ownship rows `(B, 8)` or the intruder rows `(N, 10)` through `layers` in turn |
//! | `stack` | `x` through `layers` in turn, each followed by its activation |
//! | `pair` | `act(x_a·W_aᵀ + x_b·W_bᵀ + b_a)`: one layer on the concatenation `[x_a, x_b]` |
//! | `softmax` | the row-wise softmax of `x` |
//! | `attention` | each ownship's row of `own` attending over its own rows of `h` ([`crate::ops::Attention`]'s table; no rows pool to 0) |
//!
//! An activation is `leaky` (`max(x, slope·x)`, `slope` the program's
//! `leaky_slope`) or `identity`. Intruder rows are ragged: ownship `i` owns
//! rows `offsets[i]..offsets[i + 1]`, with no padding. `outputs` names the
//! steps whose results are the policy logits, the value and (MAASA) the
//! intent logits.
//!
//! ```
//! use learning::program::{program, Step};
//! use learning::{Attention, Framework};
//!
//! let maasa = program(Framework::Maasa, Attention::Scaled);
//! let d2mav = program(Framework::D2mavA, Attention::Scaled);
//! // The intent stack, its softmax and the merge: three steps more.
//! assert_eq!((maasa.steps.len(), d2mav.steps.len()), (10, 7));
//! assert!(maasa.outputs.intent.is_some() && d2mav.outputs.intent.is_none());
//! let Step::Input { layers, .. } = &maasa.steps[0] else { panic!() };
//! assert_eq!(layers[0].layer, "own1");
//! let own1 = &maasa.layers[0];
//! assert_eq!((own1.name, own1.inputs, own1.outputs, own1.bias), ("own1", 8, 128, true));
//! ```

use crate::arch::{Framework, LEAKY_SLOPE};
use crate::forward::{forward, Input, Layer, Outputs, Pass};
use crate::ops::{Activation, Attention};
use serde::Serialize;

/// The network of one framework and attention form, as data (module docs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NetworkProgram {
    /// `"maasa"` or `"d2mav-a"`.
    pub framework: Framework,
    /// The attention form.
    pub attention: Attention,
    /// The leaky ReLUs' slope.
    pub leaky_slope: f32,
    /// Every layer of the weights, in a checkpoint's order (D2MAV-A's
    /// unused intent and merge layers included, as its checkpoints hold them).
    pub layers: Vec<LayerSpec>,
    /// The forward pass; step `i`'s result is value `i`.
    pub steps: Vec<Step>,
    /// The values that are the network's outputs.
    pub outputs: ProgramOutputs,
}

/// One layer's parameters.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct LayerSpec {
    /// `NAME.weight` (`outputs × inputs`) and `NAME.bias` in a checkpoint.
    pub name: &'static str,
    /// Input width.
    pub inputs: usize,
    /// Output width.
    pub outputs: usize,
    /// Whether it has `NAME.bias`.
    pub bias: bool,
}

/// A layer applied in a step, and the activation after it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Applied {
    /// [`LayerSpec::name`].
    pub layer: &'static str,
    /// After the layer.
    pub activation: ProgramActivation,
}

/// An activation (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ProgramActivation {
    /// `max(x, slope·x)`.
    Leaky,
    /// None.
    Identity,
}

/// Which rows an `input` step reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ProgramInput {
    /// The ownship rows.
    Own,
    /// The intruder rows.
    Intruders,
}

/// One step of the pass (module docs); values are named by the step that
/// made them.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "op", rename_all = "snake_case")]
pub enum Step {
    /// Network input rows through layers.
    Input {
        /// Which rows.
        input: ProgramInput,
        /// The layers in turn.
        layers: Vec<Applied>,
    },
    /// A value through layers.
    Stack {
        /// The value read.
        x: usize,
        /// The layers in turn.
        layers: Vec<Applied>,
    },
    /// One layer on a concatenation, the bias `a`'s layer's.
    Pair {
        /// The first part and its layer.
        a: (&'static str, usize),
        /// The second part and its (bias-free) layer.
        b: (&'static str, usize),
        /// After the sum.
        activation: ProgramActivation,
    },
    /// Row-wise softmax.
    Softmax {
        /// The value read.
        x: usize,
    },
    /// Attention pooling in the program's form with the `query`, `key` and
    /// `value` layers.
    Attention {
        /// The ownship rows (the queries).
        own: usize,
        /// The intruder rows.
        h: usize,
    },
}

/// The values that are the network's outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct ProgramOutputs {
    /// Policy logits `(B, 3)`.
    pub logits: usize,
    /// Values `(B, 1)`.
    pub value: usize,
    /// Intent logits `(N, 3)`, MAASA only.
    pub intent: Option<usize>,
}

impl NetworkProgram {
    /// The matrix products of one pass: one a layer applied, two for a
    /// layer on a concatenation, and for the attention the keys' and the
    /// values' (plus the query's in the scaled form).
    ///
    /// ```
    /// use learning::{program::program, Attention, Framework};
    /// // Own 2, intruders 2, intent 4, merge 2, attention 3, fc1 2, fc2 1, heads 2.
    /// assert_eq!(program(Framework::Maasa, Attention::Scaled).products(), 18);
    /// assert_eq!(program(Framework::D2mavA, Attention::Authors).products(), 11);
    /// ```
    pub fn products(&self) -> usize {
        let attention = if self.attention == Attention::Scaled { 3 } else { 2 };
        self.steps
            .iter()
            .map(|s| match s {
                Step::Input { layers, .. } | Step::Stack { layers, .. } => layers.len(),
                Step::Pair { .. } => 2,
                Step::Softmax { .. } => 0,
                Step::Attention { .. } => attention,
            })
            .sum()
    }
}

/// The program of `framework` with `attention`.
pub fn program(framework: Framework, attention: Attention) -> NetworkProgram {
    let mut rec = Recorder { steps: Vec::new() };
    let Outputs { logits, value, intent } = forward(&mut rec, framework);
    let layers = Layer::ALL
        .iter()
        .map(|&l| {
            let (inputs, outputs, bias) = l.shape();
            LayerSpec { name: l.name(), inputs, outputs, bias }
        })
        .collect();
    NetworkProgram {
        framework,
        attention,
        leaky_slope: LEAKY_SLOPE,
        layers,
        steps: rec.steps,
        outputs: ProgramOutputs { logits: logits.0, value: value.0, intent: intent.map(|i| i.0) },
    }
}

/// A value of the recorded pass: the step that made it.
#[derive(Debug, Clone, Copy)]
struct Node(usize);

/// The pass that writes down its steps.
struct Recorder {
    steps: Vec<Step>,
}

impl Recorder {
    fn push(&mut self, step: Step) -> Node {
        self.steps.push(step);
        Node(self.steps.len() - 1)
    }
}

fn applied(layers: &[(Layer, Activation)]) -> Vec<Applied> {
    layers.iter().map(|&(l, a)| Applied { layer: l.name(), activation: activation(a) }).collect()
}

fn activation(a: Activation) -> ProgramActivation {
    match a {
        Activation::Leaky(slope) => {
            // One slope for the whole program, as the forward pass uses.
            assert_eq!(slope, LEAKY_SLOPE, "the program records one leaky slope");
            ProgramActivation::Leaky
        }
        Activation::Identity => ProgramActivation::Identity,
    }
}

impl Pass for Recorder {
    type X<const N: usize> = Node;

    fn input<const O: usize>(&mut self, input: Input, layers: &[(Layer, Activation)]) -> Node {
        let input = match input {
            Input::Own => ProgramInput::Own,
            Input::Intruders => ProgramInput::Intruders,
        };
        self.push(Step::Input { input, layers: applied(layers) })
    }

    fn stack<const I: usize, const O: usize>(&mut self, x: Node, layers: &[(Layer, Activation)]) -> Node {
        self.push(Step::Stack { x: x.0, layers: applied(layers) })
    }

    fn pair<const IA: usize, const IB: usize, const O: usize>(
        &mut self,
        (la, a): (Layer, Node),
        (lb, b): (Layer, Node),
        act: Activation,
    ) -> Node {
        self.push(Step::Pair { a: (la.name(), a.0), b: (lb.name(), b.0), activation: activation(act) })
    }

    fn softmax<const N: usize>(&mut self, x: &Node) -> Node {
        self.push(Step::Softmax { x: x.0 })
    }

    fn attention<const D: usize>(&mut self, own: Node, h: Node) -> Node {
        self.push(Step::Attention { own: own.0, h: h.0 })
    }

    // A second handle is the same value.
    fn branch<const N: usize>(&mut self, x: &Node) -> Node {
        *x
    }

    // Record the intent branch: a program runs on any number of rows.
    fn intruder_rows(&self) -> usize {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{export, CpuNet};
    use dfdx::prelude::Cpu;

    /// The program's layers are exactly the parameters a checkpoint holds:
    /// `NAME.weight` `outputs × inputs`, `NAME.bias` where it has one.
    #[test]
    fn the_layers_are_the_checkpoints_parameters() {
        let params = export(&mut CpuNet::new(&Cpu::default()));
        let mut want = std::collections::BTreeMap::new();
        for l in &program(Framework::Maasa, Attention::Scaled).layers {
            want.insert(format!("{}.weight", l.name), vec![l.outputs, l.inputs]);
            if l.bias {
                want.insert(format!("{}.bias", l.name), vec![l.outputs]);
            }
        }
        let got: std::collections::BTreeMap<String, Vec<usize>> =
            params.into_iter().map(|(name, (shape, _))| (name, shape)).collect();
        assert_eq!(got, want);
    }

    /// Every value a step reads was made by an earlier step, and the
    /// outputs name steps of the program.
    #[test]
    fn every_step_reads_earlier_values() {
        for f in [Framework::Maasa, Framework::D2mavA] {
            let p = program(f, Attention::Authors);
            for (i, s) in p.steps.iter().enumerate() {
                let reads = match s {
                    Step::Input { .. } => vec![],
                    Step::Stack { x, .. } | Step::Softmax { x } => vec![*x],
                    Step::Pair { a, b, .. } => vec![a.1, b.1],
                    Step::Attention { own, h } => vec![*own, *h],
                };
                assert!(reads.iter().all(|&r| r < i), "{f:?} step {i} reads a later value: {s:?}");
            }
            let o = p.outputs;
            assert!([o.logits, o.value].into_iter().chain(o.intent).all(|v| v < p.steps.len()));
        }
    }
}
