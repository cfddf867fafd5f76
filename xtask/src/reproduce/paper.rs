//! The paper's reported numbers, as data, for the report to print beside ours.
//!
//! Their conventions (`docs/conventions.md`): LOS checked
//! between intruders at the 12 s decision instants, LOS figures in aircraft,
//! the best 150-episode rolling mean's weights tested over 200 episodes, W1
//! with the probability values as samples.

use super::plan::Case;

/// Table IV: training episodes until convergence, (MAASA, D2MAV-A); `None`: not reported.
pub fn convergence(case: Case) -> (Option<u64>, Option<u64>) {
    match case {
        Case::A => (Some(3110), Some(5225)),
        Case::B => (Some(28278), Some(67172)),
        Case::C => (Some(81539), None),
        Case::D => (Some(81898), None),
    }
}

/// Table V: test scores, (MAASA, D2MAV-A, Random).
pub fn test_scores(case: Case) -> [&'static str; 3] {
    match case {
        Case::A => ["49.75 ± 0.719 (median 50)", "47.52 ± 2.21 (median 48)", "19.6 ± 3.54 (median 20)"],
        Case::B => ["50.0 ± 0.0 (median 50)", "49.96 ± 0.28 (median 50)", "32.455 ± 4.31 (median 32)"],
        Case::C => ["50.0 ± 0.0 (median 50)", "49.84 ± 0.578 (median 50)", "19.62 ± 3.33 (median 20)"],
        Case::D => ["49.92 ± 0.44 (median 50)", "49.775 ± 0.689 (median 50)", "19.19 ± 3.21 (median 20)"],
    }
}

/// Table VI: case C by number of models, (models, MAASA, D2MAV-A); LOS in aircraft.
pub const MODELS: [(usize, &str, &str); 3] = [
    (1, "50.0 ± 0.0 (median 50), 0 aircraft", "50.0 ± 0.0 (median 50), 0 aircraft"),
    (3, "50.0 ± 0.0 (median 50), 0 aircraft", "49.84 ± 0.578 (median 50), 32 aircraft"),
    (5, "49.98 ± 0.199 (median 50), 4 aircraft", "49.86 ± 0.51 (median 50), 28 aircraft"),
];

/// Table VII: case C by inter-arrival window, (longest gap in minutes, MAASA, D2MAV-A).
pub const WINDOWS: [(f64, &str, &str); 3] = [
    (6.0, "50.0 ± 0.0 (median 50)", "49.84 ± 0.578 (median 50)"),
    (8.0, "50.0 ± 0.0 (median 50)", "50.0 ± 0.0 (median 50)"),
    (10.0, "50.0 ± 0.0 (median 50)", "50.0 ± 0.0 (median 50)"),
];

/// Tables VIII–IX: intent accuracy, W1 predicted and W1 uniform baseline.
pub fn intent(case: Case) -> (&'static str, &'static str, &'static str) {
    match case {
        Case::A => ("92%", "0.03 ± 0.06", "0.41 ± 0.07"),
        Case::B => ("92%", "0.02 ± 0.06", "0.42 ± 0.06"),
        Case::C => ("91%", "0.03 ± 0.07", "0.42 ± 0.06"),
        Case::D => ("89%", "0.03 ± 0.07", "0.42 ± 0.06"),
    }
}
