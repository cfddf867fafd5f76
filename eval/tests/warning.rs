//! Warning times on hand-built encounters: how long a pair had been each
//! other's intruders before their loss of separation, by intruder rule.

use agents::{observe_episode, Env, EnvConfig, EpisodeObserver, HoldPolicy, IntruderRule, Policy};
use eval::warning::{LosWarning, WarningObserver};
use scenarios::Scenario;
use strum::VariantArray;

const NMI: f64 = 1852.0;

fn warnings(sector: &str, rule: IntruderRule) -> (Vec<LosWarning>, f64) {
    let scenario = Scenario::from_toml(sector, "hand-built").unwrap();
    let speed = scenario.performance.speed_initial;
    let config = EnvConfig { intruders: rule, ..EnvConfig::default() };
    let mut env = Env::new(scenario, config).unwrap();
    let mut policies: Vec<Box<dyn Policy>> =
        (0..3).map(|_| Box::new(HoldPolicy) as Box<dyn Policy>).collect();
    let mut w = WarningObserver::default();
    observe_episode(&mut env, &mut policies, 1, &mut w as &mut dyn EpisodeObserver);
    (w.warnings, speed)
}

/// Two routes, each aircraft entering at time 0 (the first of each route).
fn sector(a: [(f64, f64); 2], b: [(f64, f64); 2]) -> String {
    let wp = |p: [(f64, f64); 2]| {
        format!("[{{ lat = {}, lon = {} }}, {{ lat = {}, lon = {} }}]", p[0].0, p[0].1, p[1].0, p[1].1)
    };
    format!(
        "name = \"w\"\n[traffic]\naircraft = 2\n[[routes]]\nid = \"a\"\nwaypoints = {}\n[[routes]]\nid = \"b\"\nwaypoints = {}\n",
        wp(a),
        wp(b)
    )
}

#[test]
fn a_right_angle_crossing_is_seen_from_the_entry() {
    // 30 nmi from the crossing on each route, at 90°: 42.4 nmi apart at entry,
    // inside the 50 nmi radius, so intruders from the first decision under
    // every rule. At one speed v the loss comes when √2·(30 nmi − v·t) = 3 nmi.
    let half = 30.0 / 60.0; // degrees of latitude
    let dlon = half / 41f64.to_radians().cos();
    let s =
        sector([(41.0, -94.0 - dlon), (41.0, -94.0 + dlon)], [(41.0 - half, -94.0), (41.0 + half, -94.0)]);
    for &rule in IntruderRule::VARIANTS {
        let (w, v) = warnings(&s, rule);
        assert_eq!(w.len(), 1, "{rule:?}: {w:?}");
        let t = (30.0 - 3.0 / 2f64.sqrt()) * NMI / v;
        assert!((w[0].warning_s - t).abs() < 3.0, "{rule:?}: {} s against {t} s", w[0].warning_s);
        assert!((w[0].airborne_s - t).abs() < 3.0);
    }
}

#[test]
fn parallel_tracks_two_nmi_apart_head_on_are_seen_only_with_zones() {
    // Head-on on parallel tracks 2 nmi apart, 60 nmi long, entering at
    // opposite ends at 0: the paper's rule never makes them intruders (their
    // routes never meet); the zones rule does from the first decision inside
    // 50 nmi, when they have closed 10 nmi at 2v. The loss comes when the
    // along-track gap is √(3² − 2²) = √5 nmi.
    let dlon = 1.0 / 41f64.to_radians().cos(); // 60 nmi of longitude at 41° N
    let off = 2.0 / 60.0;
    let s = sector([(41.0, -94.0), (41.0, -94.0 + dlon)], [(41.0 + off, -94.0 + dlon), (41.0 + off, -94.0)]);
    let (paper, v) = warnings(&s, IntruderRule::Paper);
    assert_eq!(paper.len(), 1);
    assert_eq!(paper[0].warning_s, 0.0, "never each other's intruders under the paper's rule");
    let (reachable, _) = warnings(&s, IntruderRule::Reachable);
    assert!(reachable[0].warning_s <= 24.0, "seen only within one step's reach: {:?}", reachable[0]);
    let (zones, _) = warnings(&s, IntruderRule::Zones);
    let t_loss = (60.0 - 5f64.sqrt()) * NMI / (2.0 * v);
    let first_seen = (10.0 * NMI / (2.0 * v) / 12.0).ceil() * 12.0;
    assert!(
        (zones[0].warning_s - (t_loss - first_seen)).abs() < 2.0,
        "{:?}: {} s expected",
        zones[0],
        t_loss - first_seen
    );
    assert!(zones[0].warning_s > 180.0);
}
