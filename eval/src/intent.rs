//! Intent prediction quality (the paper's Tables VIII–IX): accuracy of the
//! predicted argmax against the intruder's true argmax, and the
//! Wasserstein-1 distance between predicted and true action distributions,
//! beside the distance of a uniform prediction, under two conventions:
//!
//! - [`W1Convention::OrderedSupport`] (ours): distributions on the ordered
//!   support decelerate < hold < accelerate with unit spacing; the L1
//!   distance of the cumulative distributions. Uniform against a certain
//!   hold is 2/3, against a certain decelerate 1.
//! - [`W1Convention::ValuesAsSamples`] (the paper's, as its uniform baseline
//!   of 0.41–0.42 shows): each probability vector taken as three samples of
//!   a value, as `scipy.stats.wasserstein_distance(p, q)` does when given the
//!   vectors; with equal sample counts, the mean absolute difference of the
//!   sorted values. Uniform against any one-hot is (1/3 + 1/3 + 2/3)/3 = 4/9.

use crate::stats::Stats;
use agents::{EpisodeObserver, StepView};
use serde::Serialize;

/// Index of the largest value; ties go to the lowest index (as numpy's argmax).
pub fn argmax(p: &[f32; 3]) -> usize {
    let mut best = 0;
    for i in 1..3 {
        if p[i] > p[best] {
            best = i;
        }
    }
    best
}

/// Wasserstein-1 distance between two distributions on {0, 1, 2}: the L1
/// distance between their cumulative distributions.
pub fn wasserstein1(p: &[f32; 3], q: &[f32; 3]) -> f64 {
    let c0 = (p[0] - q[0]) as f64;
    let c1 = c0 + (p[1] - q[1]) as f64;
    c0.abs() + c1.abs()
}

/// Wasserstein-1 distance between the values of two probability vectors
/// taken as samples ([`W1Convention::ValuesAsSamples`]).
pub fn wasserstein1_values(p: &[f32; 3], q: &[f32; 3]) -> f64 {
    let sorted = |v: &[f32; 3]| {
        let mut v = v.map(f64::from);
        v.sort_by(f64::total_cmp);
        v
    };
    let (p, q) = (sorted(p), sorted(q));
    p.iter().zip(&q).map(|(a, b)| (a - b).abs()).sum::<f64>() / 3.0
}

/// How a Wasserstein-1 figure is computed (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum W1Convention {
    /// On the ordered action support: ours.
    OrderedSupport,
    /// The probability values as samples: the paper's.
    ValuesAsSamples,
}

impl W1Convention {
    /// Both, ours first.
    pub const ALL: [W1Convention; 2] = [W1Convention::OrderedSupport, W1Convention::ValuesAsSamples];

    /// The name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            W1Convention::OrderedSupport => "ordered-support",
            W1Convention::ValuesAsSamples => "values-as-samples",
        }
    }

    /// The distance under this convention.
    pub fn distance(self, p: &[f32; 3], q: &[f32; 3]) -> f64 {
        match self {
            W1Convention::OrderedSupport => wasserstein1(p, q),
            W1Convention::ValuesAsSamples => wasserstein1_values(p, q),
        }
    }
}

/// The uniform distribution.
pub const UNIFORM: [f32; 3] = [1.0 / 3.0; 3];

/// Accumulates intent metrics over test episodes.
#[derive(Debug, Default, Clone)]
pub struct IntentObserver {
    correct: usize,
    total: usize,
    /// Per convention of [`W1Convention::ALL`].
    predicted: [Vec<f64>; 2],
    uniform: [Vec<f64>; 2],
}

impl EpisodeObserver for IntentObserver {
    fn after_step(&mut self, step: &StepView<'_>) {
        for (g, predicted) in step.intents.iter().enumerate() {
            let truth = &step.transition.intruder_probs[g];
            if predicted.is_empty() || truth.len() != predicted.len() {
                continue;
            }
            for (p, t) in predicted.iter().zip(truth) {
                self.correct += usize::from(argmax(p) == argmax(t));
                self.total += 1;
                for (c, conv) in W1Convention::ALL.iter().enumerate() {
                    self.predicted[c].push(conv.distance(p, t));
                    self.uniform[c].push(conv.distance(&UNIFORM, t));
                }
            }
        }
    }
}

/// Intent metrics over a test.
#[derive(Debug, Clone, Serialize)]
pub struct IntentStats {
    /// Intruder predictions compared.
    pub predictions: usize,
    /// Fraction whose argmax matched the true argmax.
    pub accuracy: f64,
    /// W1(predicted, true), ordered support (ours).
    pub wasserstein: Stats,
    /// W1(uniform, true), ordered support (ours).
    pub uniform_wasserstein: Stats,
    /// W1(predicted, true), values as samples (the paper's).
    pub wasserstein_paper: Stats,
    /// W1(uniform, true), values as samples (the paper's).
    pub uniform_wasserstein_paper: Stats,
}

impl IntentObserver {
    /// Merges another observer's counts.
    pub fn merge(&mut self, other: IntentObserver) {
        self.correct += other.correct;
        self.total += other.total;
        for c in 0..2 {
            self.predicted[c].extend(&other.predicted[c]);
            self.uniform[c].extend(&other.uniform[c]);
        }
    }

    /// The metrics, if any prediction was made.
    pub fn stats(&self) -> Option<IntentStats> {
        (self.total > 0).then(|| IntentStats {
            predictions: self.total,
            accuracy: self.correct as f64 / self.total as f64,
            wasserstein: Stats::of(self.predicted[0].iter().copied()),
            uniform_wasserstein: Stats::of(self.uniform[0].iter().copied()),
            wasserstein_paper: Stats::of(self.predicted[1].iter().copied()),
            uniform_wasserstein_paper: Stats::of(self.uniform[1].iter().copied()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn wasserstein_by_hand() {
        assert_relative_eq!(wasserstein1(&[1.0, 0.0, 0.0], &[0.0, 0.0, 1.0]), 2.0);
        assert_relative_eq!(wasserstein1(&[1.0, 0.0, 0.0], &[0.0, 1.0, 0.0]), 1.0);
        assert_relative_eq!(wasserstein1(&[0.5, 0.5, 0.0], &[0.5, 0.5, 0.0]), 0.0);
        // Uniform against a certain hold: |1/3 − 0| + |2/3 − 1| = 2/3.
        assert_relative_eq!(wasserstein1(&UNIFORM, &[0.0, 1.0, 0.0]), 2.0 / 3.0, epsilon = 1e-6);
        // Symmetric.
        let (p, q) = ([0.2, 0.3, 0.5], [0.6, 0.1, 0.3]);
        assert_relative_eq!(wasserstein1(&p, &q), wasserstein1(&q, &p));
        assert_relative_eq!(wasserstein1(&p, &q), 0.4 + 0.2, epsilon = 1e-6);
    }

    #[test]
    fn uniform_against_one_hot_under_both_conventions() {
        for one_hot in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
            // The paper's: sorted {1/3, 1/3, 1/3} against {0, 0, 1}.
            let paper = W1Convention::ValuesAsSamples.distance(&UNIFORM, &one_hot);
            assert_relative_eq!(paper, 4.0 / 9.0, epsilon = 1e-6);
        }
        let ours = |p| W1Convention::OrderedSupport.distance(&UNIFORM, &p);
        assert_relative_eq!(ours([0.0, 1.0, 0.0]), 2.0 / 3.0, epsilon = 1e-6);
        assert_relative_eq!(ours([1.0, 0.0, 0.0]), 1.0, epsilon = 1e-6);
        assert_relative_eq!(ours([0.0, 0.0, 1.0]), 1.0, epsilon = 1e-6);
        // Values as samples ignore which action has which probability.
        assert_eq!(wasserstein1_values(&[0.7, 0.2, 0.1], &[0.1, 0.2, 0.7]), 0.0);
        assert_relative_eq!(
            wasserstein1_values(&[0.5, 0.5, 0.0], &[0.0, 0.0, 1.0]),
            (0.0 + 0.5 + 0.5) / 3.0,
            epsilon = 1e-6
        );
    }

    #[test]
    fn argmax_ties_go_to_the_lowest_index() {
        assert_eq!(argmax(&[0.34, 0.33, 0.33]), 0);
        assert_eq!(argmax(&[0.33, 0.33, 0.34]), 2);
        assert_eq!(argmax(&[0.3, 0.35, 0.35]), 1);
        assert_eq!(argmax(&[1.0 / 3.0; 3]), 0);
    }
}
