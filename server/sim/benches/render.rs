//! One 480 x 480 `rgb_array` frame of the paper circle (500-point path, full trail), from each
//! camera, beside a baseline that only clears a pixmap and packs it to RGB, so the figures can
//! be read as ratios within one run.
//!
//! `cargo bench -p quadzen-sim --bench render`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use quadzen_sim::frames::Vec3;
use quadzen_sim::render::{Camera, Scene, TRAIL_CAPACITY, Trail, blank, render};
use quadzen_sim::scenario::Scenario;

const CIRCLE: &str = include_str!("../../../scenarios/circle.toml");
const SIDE: u32 = 480;
const PATH_POINTS: usize = 500;

fn bench(c: &mut Criterion) {
    let scenario = Scenario::from_toml(CIRCLE, "circle.toml").expect("circle.toml parses");
    let period = scenario.reference().period().expect("the circle repeats");
    let path: Vec<Vec3> =
        (0..=PATH_POINTS).map(|i| scenario.reference().sample(period * i as f64 / PATH_POINTS as f64).p).collect();

    // Fly long enough to fill the trail, one point per control step as a viewer would.
    let mut flight = scenario.flight();
    let mut trail = Trail::new();
    let mut last = flight.step();
    for _ in 0..TRAIL_CAPACITY {
        trail.push(last.p);
        last = flight.step();
    }
    assert!(flight.crashed().is_none(), "the circle flight should not crash");
    let vehicle = &scenario.plant().vehicle;
    let scene = Scene {
        p: last.p,
        q: last.q,
        p_ref: last.p_ref,
        path: &path,
        trail: &trail,
        arm_x: vehicle.arm_x,
        arm_y: vehicle.arm_y,
    };

    let mut g = c.benchmark_group("render_480");
    let mut out = Vec::new();
    for (name, camera) in [("circle_chase", Camera::Chase), ("circle_fixed", Camera::Fixed)] {
        g.bench_function(name, |b| {
            b.iter(|| {
                render(black_box(&scene), camera, SIDE, SIDE, &mut out).expect("renders");
                black_box(out.len())
            })
        });
    }
    // The floor under any frame: the renderer's own clear and RGBA-to-RGB packing.
    g.bench_function("baseline_clear_and_pack", |b| {
        b.iter(|| {
            blank(SIDE, SIDE, &mut out).expect("a valid size");
            black_box(out.len())
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
