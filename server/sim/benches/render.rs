//! One 480 x 480 `rgb_array` frame of the paper circle (500-point path, full trail), from each
//! camera, beside a baseline that only clears a pixmap and packs it to RGB, so the figures can
//! be read as ratios within one run.
//!
//! `cargo bench -p quadzen-sim --bench render`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use quadzen_sim::Scenario;
use quadzen_sim::frames::Vec3;
use quadzen_sim::render::{Camera, Scene, TRAIL_CAPACITY, Trail, render};
use tiny_skia::{Color, PixmapMut};

const CIRCLE: &str = include_str!("../../../scenarios/circle.toml");
const SIDE: u32 = 480;
const PATH_POINTS: usize = 500;

fn bench(c: &mut Criterion) {
    let scenario = Scenario::from_toml(CIRCLE, "circle.toml").expect("circle.toml parses");
    let period = scenario.reference.period().expect("the circle repeats");
    let path: Vec<Vec3> =
        (0..=PATH_POINTS).map(|i| scenario.reference.sample(period * i as f64 / PATH_POINTS as f64).p).collect();

    // Fly long enough to fill the trail, one point per control step as a viewer would.
    let mut flight = scenario.flight();
    let mut trail = Trail::new();
    let mut last = flight.step();
    for _ in 0..TRAIL_CAPACITY {
        trail.push(last.p);
        last = flight.step();
    }
    assert!(flight.crashed().is_none(), "the circle flight should not crash");
    let vehicle = &scenario.plant.vehicle;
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
    // The floor under any frame: the renderer's own clear and RGBA-to-RGB packing, redone
    // here since it is not public.
    g.bench_function("baseline_clear_and_pack", |b| {
        b.iter(|| {
            let pixels = (SIDE * SIDE) as usize;
            out.resize(4 * pixels, 0);
            let mut pixmap = PixmapMut::from_bytes(&mut out, SIDE, SIDE).expect("a valid size");
            pixmap.fill(Color::from_rgba8(244, 244, 238, 255));
            pack(&mut out, pixels);
            black_box(out.len())
        })
    });
    g.finish();
}

/// A copy of `render::frame::rgba_to_rgb_in_place` (private to the crate), so that the
/// baseline packs exactly as a frame does.
fn pack(buf: &mut Vec<u8>, pixels: usize) {
    #[inline(always)]
    fn block(src: &[u8], dst: &mut [u8]) {
        for (d, s) in dst.chunks_exact_mut(3).zip(src.chunks_exact(4)) {
            d.copy_from_slice(&s[..3]);
        }
    }
    let blocks = pixels / 4;
    let mut i0 = 0;
    while i0 < blocks {
        let i1 = (i0 + i0 / 3).min(blocks);
        if i1 == i0 {
            let mut px = [0u8; 16];
            px.copy_from_slice(&buf[16 * i0..16 * i0 + 16]);
            block(&px, &mut buf[12 * i0..12 * i0 + 12]);
            i0 += 1;
            continue;
        }
        let (head, tail) = buf.split_at_mut(16 * i0);
        for (d, s) in head[12 * i0..12 * i1].chunks_exact_mut(12).zip(tail[..16 * (i1 - i0)].chunks_exact(16)) {
            block(s, d);
        }
        i0 = i1;
    }
    for i in 4 * blocks..pixels {
        buf.copy_within(4 * i..4 * i + 3, 3 * i);
    }
    buf.truncate(3 * pixels);
}

criterion_group!(benches, bench);
criterion_main!(benches);
