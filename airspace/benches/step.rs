//! Simulator throughput in aircraft-steps per second: one aircraft advanced
//! one 12 s decision step, with exact loss-of-separation detection.
//!
//! - `case_a_episode`: two 225 nmi routes crossing once, 50 aircraft an
//!   episode at 3–6 min inter-arrival, flown to the end with random advisories.
//! - `dense_1000`: 1,000 aircraft airborne at once on 20 crossing routes (a
//!   10 × 10 grid of 600 km routes), ten steps.
#![allow(missing_docs)]

use airspace::arrivals::schedule;
use airspace::{
    GeoRoute, LatLon, Performance, Route, Sector, SimConfig, Simulator, SpeedAdvisory, TrafficConfig,
};
use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use glam::DVec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::sync::Arc;

fn case_a() -> Arc<Sector> {
    let r = |id: &str, a: (f64, f64), b: (f64, f64)| GeoRoute {
        id: id.into(),
        waypoints: vec![LatLon::new(a.0, a.1), LatLon::new(b.0, b.1)],
    };
    Arc::new(
        Sector::from_geographic(&[
            r("1", (41.0144, -95.0246), (41.5919, -90.1034)),
            r("2", (41.5919, -95.0246), (41.0144, -90.1034)),
        ])
        .unwrap(),
    )
}

/// Flies one episode; returns the aircraft-steps flown.
fn episode(sector: &Arc<Sector>, seed: u64) -> u64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let plan = schedule(2, &TrafficConfig::default(), Performance::a320(), &mut rng).unwrap();
    let mut sim = Simulator::new(sector.clone(), SimConfig::default()).unwrap();
    sim.reset(plan).unwrap();
    let mut flown = 0;
    while !sim.is_done() {
        for i in 0..sim.aircraft().len() {
            sim.advise(i, SpeedAdvisory::ALL[rng.gen_range(0..3)]);
        }
        flown += sim.aircraft().len() as u64;
        black_box(sim.step());
    }
    flown
}

fn dense() -> Simulator {
    let mut routes = Vec::new();
    for k in 0..10 {
        let c = k as f64 * 60_000.0;
        routes.push(
            Route::new(format!("e{k}"), vec![DVec2::new(0.0, c), DVec2::new(600_000.0, c + 1.0)]).unwrap(),
        );
        routes.push(
            Route::new(
                format!("n{k}"),
                vec![DVec2::new(c + 30_000.0, -30_000.0), DVec2::new(c + 30_000.0, 630_000.0)],
            )
            .unwrap(),
        );
    }
    let mut sim =
        Simulator::new(Arc::new(Sector::from_planar(routes).unwrap()), SimConfig::default()).unwrap();
    let p = Performance::a320();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for r in 0..20 {
        // 50 aircraft a route, 11 km apart (beyond 3 nmi in trail), each lane offset at random.
        let offset = rng.gen_range(0.0..11_000.0);
        for k in 0..50 {
            sim.spawn(r, offset + k as f64 * 11_000.0, p.speed_initial, p).unwrap();
        }
    }
    assert_eq!(sim.aircraft().len(), 1000);
    sim
}

fn run_dense(mut sim: Simulator, steps: usize) -> u64 {
    let mut flown = 0;
    for _ in 0..steps {
        flown += sim.aircraft().len() as u64;
        black_box(sim.step());
    }
    flown
}

fn bench(c: &mut Criterion) {
    let sector = case_a();
    let mut g = c.benchmark_group("aircraft_steps");
    g.throughput(Throughput::Elements(episode(&sector, 1)));
    g.bench_function("case_a_episode", |b| b.iter(|| episode(&sector, 1)));
    let start = dense();
    g.throughput(Throughput::Elements(run_dense(start.clone(), 10)));
    g.bench_function("dense_1000", |b| {
        b.iter_batched(|| start.clone(), |s| run_dense(s, 10), BatchSize::LargeInput)
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
