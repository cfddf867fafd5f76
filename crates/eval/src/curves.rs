//! Learning curves: rolling means and the paper's convergence criterion.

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
