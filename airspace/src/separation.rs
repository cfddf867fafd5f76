//! Exact loss-of-separation detection between decision steps.
//!
//! Over a step each aircraft's motion is a short list of [`Motion`] pieces:
//! straight segments with constant acceleration along them (a piece ends where
//! the aircraft turns at a waypoint, reaches its target speed, or reaches its
//! goal). Over the time two pieces share, the relative position is a vector
//! quadratic `r(σ) = c0 + c1·σ + c2·σ²`, so `|r|²` is a quartic whose critical
//! points are the real roots of the cubic `r·r'`. Between consecutive critical
//! points `|r|²` is monotone; its minimum is at one of them, and the first time
//! it drops below the separation distance is found by bisection inside the one
//! monotone interval where it does. Nothing is sampled, so a brief loss of
//! separation inside a step is never missed.

use glam::DVec2;

/// An aircraft's motion over a time interval: a straight line at constant
/// acceleration along it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// Start of the interval, s (from the start of the step).
    pub t0: f64,
    /// End of the interval, s.
    pub t1: f64,
    /// Position at `t0`.
    pub position: DVec2,
    /// Velocity vector at `t0`, m/s.
    pub velocity: DVec2,
    /// Acceleration vector, m/s² (along the velocity).
    pub acceleration: DVec2,
}

impl Motion {
    /// Position at time `t` (extrapolated outside the interval).
    pub fn position_at(&self, t: f64) -> DVec2 {
        let s = t - self.t0;
        self.position + self.velocity * s + self.acceleration * (0.5 * s * s)
    }

    /// Velocity at time `t`.
    pub fn velocity_at(&self, t: f64) -> DVec2 {
        self.velocity + self.acceleration * (t - self.t0)
    }
}

/// What two aircraft's motions did to their separation over the time they share.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Encounter {
    /// The first time their distance was below the separation distance, if it was.
    pub loss: Option<f64>,
    /// The closest distance, m.
    pub min_distance: f64,
    /// When it occurred, s.
    pub min_time: f64,
}

/// Bisection steps for the time of loss: 2⁻⁶⁰ of a 12 s step is far below
/// any meaningful time.
const BISECTION_STEPS: u32 = 60;

/// The encounter of two aircraft given their pieces (each list in time order,
/// contiguous), over the time both are flying; `None` if they never fly at
/// the same time.
pub fn encounter(a: &[Motion], b: &[Motion], separation: f64) -> Option<Encounter> {
    let limit = separation * separation;
    let mut best: Option<Encounter> = None;
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        let (ma, mb) = (&a[i], &b[j]);
        let t0 = ma.t0.max(mb.t0);
        let t1 = ma.t1.min(mb.t1);
        if t1 >= t0 {
            let e = pieces(ma, mb, t0, t1, limit);
            best = Some(match best {
                None => e,
                Some(prev) => Encounter {
                    loss: prev.loss.or(e.loss),
                    ..if e.min_distance < prev.min_distance { e } else { prev }
                },
            });
        }
        if ma.t1 <= mb.t1 {
            i += 1;
        } else {
            j += 1;
        }
    }
    best
}

/// The encounter of two single pieces over `[t0, t1]`; `limit` is the squared
/// separation distance.
fn pieces(a: &Motion, b: &Motion, t0: f64, t1: f64, limit: f64) -> Encounter {
    // Work in u ∈ [0, 1] over the interval so the coefficients share one scale (metres).
    let span = t1 - t0;
    let c0 = a.position_at(t0) - b.position_at(t0);
    let c1 = (a.velocity_at(t0) - b.velocity_at(t0)) * span;
    let c2 = (a.acceleration - b.acceleration) * (0.5 * span * span);
    let f = |u: f64| (c0 + c1 * u + c2 * (u * u)).length_squared();

    // Candidate minima: the ends and the critical points inside.
    let mut points = [0.0, 1.0, 0.0, 0.0, 0.0];
    let mut n = 2;
    let (roots, count) = critical_points(c0, c1, c2);
    for &u in &roots[..count] {
        if u > 0.0 && u < 1.0 {
            points[n] = u;
            n += 1;
        }
    }
    let points = &mut points[..n];
    points.sort_unstable_by(f64::total_cmp);

    let (mut min_u, mut min_f) = (0.0, f(0.0));
    let mut loss = (min_f < limit).then_some(0.0);
    for w in points.windows(2) {
        let (lo, hi) = (w[0], w[1]);
        let f_hi = f(hi);
        if f_hi < min_f {
            (min_u, min_f) = (hi, f_hi);
        }
        if loss.is_none() && f_hi < limit {
            // f is monotone on [lo, hi], f(lo) ≥ limit > f(hi): one crossing.
            let (mut l, mut h) = (lo, hi);
            for _ in 0..BISECTION_STEPS {
                let m = 0.5 * (l + h);
                if f(m) < limit {
                    h = m;
                } else {
                    l = m;
                }
            }
            loss = Some(h);
        }
    }
    Encounter { loss: loss.map(|u| t0 + u * span), min_distance: min_f.sqrt(), min_time: t0 + min_u * span }
}

/// Real roots of d/du |c0 + c1·u + c2·u²|² / 2, a cubic, polished by Newton
/// steps (the closed form loses digits when the acceleration term is small).
/// Returns the roots and how many there are.
fn critical_points(c0: DVec2, c1: DVec2, c2: DVec2) -> ([f64; 3], usize) {
    let k3 = 2.0 * c2.dot(c2);
    let k2 = 3.0 * c1.dot(c2);
    let k1 = c1.dot(c1) + 2.0 * c0.dot(c2);
    let k0 = c0.dot(c1);
    let mut out = [0.0; 3];
    if k3 == 0.0 && k2 == 0.0 {
        // Both at constant velocity (the common case): the classic closest approach.
        if k1 > 0.0 {
            out[0] = -k0 / k1;
            return (out, 1);
        }
        return (out, 0);
    }
    let roots = roots::find_roots_cubic(k3, k2, k1, k0);
    let found = roots.as_ref();
    for (slot, &root) in out.iter_mut().zip(found) {
        let mut u = root;
        for _ in 0..3 {
            let d = (3.0 * k3 * u + 2.0 * k2) * u + k1;
            if d == 0.0 {
                break;
            }
            u -= (((k3 * u + k2) * u + k1) * u + k0) / d;
        }
        *slot = u;
    }
    (out, found.len().min(3))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn straight(p: (f64, f64), v: (f64, f64), t1: f64) -> Motion {
        Motion {
            t0: 0.0,
            t1,
            position: DVec2::new(p.0, p.1),
            velocity: DVec2::new(v.0, v.1),
            acceleration: DVec2::ZERO,
        }
    }

    #[test]
    fn head_on_closest_approach_is_exact() {
        // 10 km apart, closing at 400 m/s: they meet at t = 25 s with 0 m lateral offset... offset 1000 m.
        let a = straight((0.0, 0.0), (200.0, 0.0), 60.0);
        let b = straight((10_000.0, 1_000.0), (-200.0, 0.0), 60.0);
        let e = encounter(&[a], &[b], 5_556.0).unwrap();
        assert_relative_eq!(e.min_time, 25.0, epsilon = 1e-9);
        assert_relative_eq!(e.min_distance, 1_000.0, epsilon = 1e-6);
        // Loss when the along distance is sqrt(5556² − 1000²) = 5465.26 m: t = (10000 − 5465.26)/400.
        let expected = (10_000.0 - (5_556.0f64.powi(2) - 1e6).sqrt()) / 400.0;
        assert_relative_eq!(e.loss.unwrap(), expected, epsilon = 1e-9);
    }

    #[test]
    fn symmetric_in_the_pair() {
        let a = straight((0.0, 0.0), (200.0, 50.0), 12.0);
        let b = straight((3_000.0, 2_000.0), (-20.0, -180.0), 12.0);
        let ab = encounter(&[a], &[b], 5_556.0).unwrap();
        let ba = encounter(&[b], &[a], 5_556.0).unwrap();
        assert_relative_eq!(ab.min_distance, ba.min_distance);
        assert_eq!(ab.loss, ba.loss);
    }

    #[test]
    fn accelerating_overtake_minimum_is_found() {
        // b ahead in trail by 6000 m at 150 m/s; a behind at 150 m/s accelerating 0.5 m/s².
        let a = Motion {
            t0: 0.0,
            t1: 12.0,
            position: DVec2::ZERO,
            velocity: DVec2::new(150.0, 0.0),
            acceleration: DVec2::new(0.5, 0.0),
        };
        let b = straight((6_000.0, 0.0), (150.0, 0.0), 12.0);
        let e = encounter(&[a], &[b], 5_556.0).unwrap();
        // Gap shrinks by 0.25 t²: 36 m after 12 s.
        assert_relative_eq!(e.min_distance, 6_000.0 - 36.0, epsilon = 1e-6);
        assert_relative_eq!(e.min_time, 12.0);
        assert!(e.loss.is_none());
        // With a 5990 m threshold the loss is when 0.25 t² = 10: t = sqrt(40).
        let e = encounter(&[a], &[b], 5_990.0).unwrap();
        assert_relative_eq!(e.loss.unwrap(), 40f64.sqrt(), epsilon = 1e-9);
    }

    #[test]
    fn pieces_are_walked_in_time() {
        // a turns at t = 6 s from east to north; b sits still at the turn point + 100 m north.
        let a1 = straight((0.0, 0.0), (100.0, 0.0), 6.0);
        let a2 = Motion {
            t0: 6.0,
            t1: 12.0,
            position: DVec2::new(600.0, 0.0),
            velocity: DVec2::new(0.0, 100.0),
            acceleration: DVec2::ZERO,
        };
        let b = straight((600.0, 700.0), (0.0, 0.0), 12.0);
        let e = encounter(&[a1, a2], &[b], 200.0).unwrap();
        assert_relative_eq!(e.min_distance, 100.0, epsilon = 1e-9);
        assert_relative_eq!(e.min_time, 12.0);
        assert_relative_eq!(e.loss.unwrap(), 11.0, epsilon = 1e-9);
    }

    #[test]
    fn disjoint_times_do_not_meet() {
        let a = straight((0.0, 0.0), (100.0, 0.0), 5.0);
        let mut b = straight((0.0, 0.0), (100.0, 0.0), 12.0);
        b.t0 = 6.0;
        assert!(encounter(&[a], &[b], 1e6).is_none());
    }
}
