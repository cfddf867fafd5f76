//! Learning curves: rolling means and the paper's convergence criterion.
//!
//! One window serves every curve, table and best-weights choice:
//! [`ROLLING_WINDOW`] = 150 episodes, the paper's (Table IV, "best model
//! weights from training").

/// The rolling window of the paper's convergence criterion and of the best
/// weights, episodes.
pub const ROLLING_WINDOW: usize = 150;
/// The score of a perfect episode (every aircraft at its goal, no LOS) in the
/// paper's 50-aircraft episodes; convergence is a full window at this mean.
pub const PERFECT_SCORE: f64 = 50.0;

/// Follows a training run's scores and says when a full window's mean is the
/// best so far (the paper tests those weights).
///
/// ```
/// let mut best = eval::curves::RollingBest::new(2);
/// assert_eq!(best.push(40.0), None); // not a full window yet
/// assert_eq!(best.push(44.0), Some(42.0));
/// assert_eq!(best.push(38.0), None); // 41 < 42
/// assert_eq!(best.push(50.0), Some(44.0));
/// assert_eq!(best.best(), Some((3, 44.0)));
/// ```
#[derive(Debug, Clone)]
pub struct RollingBest {
    window: usize,
    recent: std::collections::VecDeque<f64>,
    seen: usize,
    best: Option<(usize, f64)>,
}

impl RollingBest {
    /// A tracker over `window` episodes (at least 1).
    pub fn new(window: usize) -> Self {
        Self { window: window.max(1), recent: Default::default(), seen: 0, best: None }
    }

    /// Adds the next episode's score; returns the window's mean when it is a
    /// new best (strictly higher than any earlier full window).
    pub fn push(&mut self, score: f64) -> Option<f64> {
        self.recent.push_back(score);
        if self.recent.len() > self.window {
            self.recent.pop_front();
        }
        self.seen += 1;
        if self.recent.len() < self.window {
            return None;
        }
        // Summed afresh (150 additions) so the value never drifts over long runs.
        let mean = self.recent.iter().sum::<f64>() / self.window as f64;
        let improved = self.best.is_none_or(|(_, b)| mean > b + 1e-9);
        improved.then(|| {
            self.best = Some((self.seen - 1, mean));
            mean
        })
    }

    /// The mean of the latest full window, if there is one.
    pub fn current(&self) -> Option<f64> {
        (self.recent.len() == self.window).then(|| self.recent.iter().sum::<f64>() / self.window as f64)
    }

    /// The best full window so far: (0-based index of its last episode, mean).
    pub fn best(&self) -> Option<(usize, f64)> {
        self.best
    }

    /// Whether the latest full window meets the paper's convergence criterion.
    pub fn converged(&self) -> bool {
        self.current().is_some_and(|m| m >= PERFECT_SCORE - 1e-9)
    }
}

/// Rolling mean over `window` values ending at each index; indices before a
/// full window average what there is (pandas' `min_periods=1`).
pub fn rolling_mean(values: &[f64], window: usize) -> Vec<f64> {
    let window = window.max(1);
    let mut out = Vec::with_capacity(values.len());
    let mut sum = 0.0;
    for (i, v) in values.iter().enumerate() {
        sum += v;
        if i >= window {
            sum -= values[i - window];
        }
        out.push(sum / (i + 1).min(window) as f64);
    }
    out
}

/// The paper's convergence (Table IV): the first episode (0-based index of
/// its last episode) whose full `window`-episode rolling mean reaches `target`.
pub fn first_convergence(scores: &[f64], window: usize, target: f64) -> Option<usize> {
    if window == 0 || scores.len() < window {
        return None;
    }
    let mut sum: f64 = scores[..window].iter().sum();
    // Scores are whole numbers: compare with a tolerance against rounding in the sum.
    let reached = |s: f64| s / window as f64 >= target - 1e-9;
    if reached(sum) {
        return Some(window - 1);
    }
    for i in window..scores.len() {
        sum += scores[i] - scores[i - window];
        if reached(sum) {
            return Some(i);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn rolling_by_hand() {
        let r = rolling_mean(&[1.0, 2.0, 3.0, 4.0, 5.0], 2);
        assert_eq!(r, vec![1.0, 1.5, 2.5, 3.5, 4.5]);
        let r = rolling_mean(&[3.0, 3.0, 6.0], 5);
        assert_relative_eq!(r[2], 4.0);
    }

    #[test]
    fn convergence_by_hand() {
        let mut s = vec![49.0; 10];
        assert_eq!(first_convergence(&s, 3, 50.0), None);
        s.extend([50.0, 50.0, 50.0, 49.0]);
        assert_eq!(first_convergence(&s, 3, 50.0), Some(12));
        assert_eq!(first_convergence(&[50.0; 3], 3, 50.0), Some(2));
        assert_eq!(first_convergence(&[50.0; 2], 3, 50.0), None);
    }
}
