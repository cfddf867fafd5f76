//! Broad phase: which aircraft pairs could lose separation this step, so the
//! exact test runs on few pairs. Each aircraft's swept path over the step is
//! boxed and grown by half the separation distance; pairs whose boxes overlap
//! are candidates. Sort-and-sweep along x keeps the cost near-linear for en
//! route traffic, whose aircraft are strung out along routes.

use glam::DVec2;
use serde::{Deserialize, Serialize};

/// How candidate pairs are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BroadPhase {
    /// Sort the boxes by their lowest x and sweep: O(n log n + pairs).
    #[default]
    SweepAndPrune,
    /// Every pair, no boxes: the O(n²) reference.
    AllPairs,
}

/// An axis-aligned box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Lowest corner.
    pub min: DVec2,
    /// Highest corner.
    pub max: DVec2,
}

impl Aabb {
    /// The empty box, which grows to fit what is added.
    pub const EMPTY: Aabb = Aabb { min: DVec2::INFINITY, max: DVec2::NEG_INFINITY };

    /// Grows the box to hold `p`.
    pub fn add(&mut self, p: DVec2) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }

    /// The box grown by `margin` on every side.
    pub fn grown(self, margin: f64) -> Aabb {
        Aabb { min: self.min - DVec2::splat(margin), max: self.max + DVec2::splat(margin) }
    }

    /// Whether two boxes overlap (touching counts).
    pub fn overlaps(&self, other: &Aabb) -> bool {
        self.min.x <= other.max.x
            && other.min.x <= self.max.x
            && self.min.y <= other.max.y
            && other.min.y <= self.max.y
    }
}

impl BroadPhase {
    /// Writes the candidate pairs `(i, j)`, `i < j`, of `boxes` into `pairs`
    /// (cleared first); `order` is scratch space kept by the caller so that no
    /// step allocates.
    pub fn pairs(self, boxes: &[Aabb], order: &mut Vec<u32>, pairs: &mut Vec<(u32, u32)>) {
        pairs.clear();
        let n = u32::try_from(boxes.len()).expect("sector files hold at most 10,000 aircraft");
        match self {
            BroadPhase::AllPairs => {
                for i in 0..n {
                    for j in i + 1..n {
                        pairs.push((i, j));
                    }
                }
            }
            BroadPhase::SweepAndPrune => {
                order.clear();
                order.extend(0..n);
                order.sort_unstable_by(|&a, &b| boxes[a as usize].min.x.total_cmp(&boxes[b as usize].min.x));
                for (k, &i) in order.iter().enumerate() {
                    let bi = &boxes[i as usize];
                    for &j in &order[k + 1..] {
                        let bj = &boxes[j as usize];
                        if bj.min.x > bi.max.x {
                            break;
                        }
                        if bi.min.y <= bj.max.y && bj.min.y <= bi.max.y {
                            pairs.push((i.min(j), i.max(j)));
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x: f64, y: f64) -> Aabb {
        Aabb { min: DVec2::new(x, y), max: DVec2::new(x + 1.0, y + 1.0) }
    }

    #[test]
    fn sweep_finds_overlapping_pairs_only() {
        let boxes =
            [square(0.0, 0.0), square(0.5, 0.5), square(0.5, 5.0), square(10.0, 0.0), square(1.0, 1.0)];
        let (mut order, mut pairs) = (Vec::new(), Vec::new());
        BroadPhase::SweepAndPrune.pairs(&boxes, &mut order, &mut pairs);
        pairs.sort_unstable();
        let mut brute: Vec<(u32, u32)> = Vec::new();
        for i in 0..boxes.len() {
            for j in i + 1..boxes.len() {
                if boxes[i].overlaps(&boxes[j]) {
                    brute.push((u32::try_from(i).unwrap(), u32::try_from(j).unwrap()));
                }
            }
        }
        assert_eq!(pairs, brute);
        assert_eq!(pairs, vec![(0, 1), (0, 4), (1, 4)]);
        BroadPhase::AllPairs.pairs(&boxes, &mut order, &mut pairs);
        assert_eq!(pairs.len(), 10);
    }
}
