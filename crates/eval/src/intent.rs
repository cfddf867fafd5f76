//! Intent prediction quality (the paper's Tables VIII–IX): accuracy of the
//! predicted argmax against the intruder's true argmax, and the
//! Wasserstein-1 distance between predicted and true action distributions on
//! the ordered support decelerate < hold < accelerate (unit spacing), beside
//! the distance of a uniform prediction.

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

/// The uniform distribution.
pub const UNIFORM: [f32; 3] = [1.0 / 3.0; 3];

/// Accumulates intent metrics over test episodes.
#[derive(Debug, Default, Clone)]
pub struct IntentObserver {
    correct: usize,
    total: usize,
    predicted: Vec<f64>,
    uniform: Vec<f64>,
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
                self.predicted.push(wasserstein1(p, t));
                self.uniform.push(wasserstein1(&UNIFORM, t));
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
    /// W1(predicted, true).
    pub wasserstein: Stats,
    /// W1(uniform, true).
    pub uniform_wasserstein: Stats,
}

impl IntentObserver {
    /// Merges another observer's counts.
    pub fn merge(&mut self, other: IntentObserver) {
        self.correct += other.correct;
        self.total += other.total;
        self.predicted.extend(other.predicted);
        self.uniform.extend(other.uniform);
    }

    /// The metrics, if any prediction was made.
    pub fn stats(&self) -> Option<IntentStats> {
        (self.total > 0).then(|| IntentStats {
            predictions: self.total,
            accuracy: self.correct as f64 / self.total as f64,
            wasserstein: Stats::of(self.predicted.iter().copied()),
            uniform_wasserstein: Stats::of(self.uniform.iter().copied()),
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
    fn argmax_ties_go_to_the_lowest_index() {
        assert_eq!(argmax(&[0.34, 0.33, 0.33]), 0);
        assert_eq!(argmax(&[0.33, 0.33, 0.34]), 2);
        assert_eq!(argmax(&[0.3, 0.35, 0.35]), 1);
        assert_eq!(argmax(&[1.0 / 3.0; 3]), 0);
    }
}
