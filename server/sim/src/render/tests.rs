//! Frame-level tests: vehicle, trail and path are found by their colours.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use super::scene::{BACKGROUND, FRONT, GRID, PATH, REAR, REFERENCE, SHADOW, TRAIL};
use super::*;
use crate::frames::{Quat, Vec3};

const W: u32 = 240;
const H: u32 = 240;

/// A 1 m square at z = 1 around the origin: the fixed camera frames it from close, so the
/// vehicle spans a couple of dozen pixels.
fn square() -> Vec<Vec3> {
    [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5), (-0.5, -0.5)]
        .iter()
        .map(|&(x, y)| Vec3::new(x, y, 1.0))
        .collect()
}

fn scene<'a>(p: Vec3, q: Quat, path: &'a [Vec3], trail: &'a Trail) -> Scene<'a> {
    Scene { p, q, p_ref: path.first().copied().unwrap_or(p), path, trail, arm_x: 0.075, arm_y: 0.1 }
}

fn draw(scene: &Scene<'_>, camera: Camera) -> Vec<u8> {
    let mut out = Vec::new();
    render(scene, camera, W, H, &mut out).expect("renders");
    out
}

/// Pixel coordinates of the pixels of colour `rgb`, alone or blended at least half with the
/// background (anti-aliased edges); blends with any other colour are not counted.
fn find(frame: &[u8], rgb: [u8; 3]) -> Vec<(f64, f64)> {
    let (c, bg) = (rgb.map(f64::from), BACKGROUND.map(f64::from));
    let d: Vec<f64> = (0..3).map(|k| c[k] - bg[k]).collect();
    let dd: f64 = d.iter().map(|x| x * x).sum();
    frame
        .chunks_exact(3)
        .enumerate()
        .filter(|(_, px)| {
            let e: Vec<f64> = (0..3).map(|k| f64::from(px[k]) - bg[k]).collect();
            // The share of `rgb` in the pixel, and how far the pixel is off the blend line.
            let alpha = if dd == 0.0 { 1.0 } else { (0..3).map(|k| e[k] * d[k]).sum::<f64>() / dd };
            let off = (0..3).map(|k| (e[k] - alpha * d[k]).abs()).fold(0.0, f64::max);
            (0.5..=1.1).contains(&alpha) && off <= 12.0
        })
        .map(|(i, _)| ((i % W as usize) as f64 + 0.5, (i / W as usize) as f64 + 0.5))
        .collect()
}

fn centroid(pixels: &[(f64, f64)]) -> (f64, f64) {
    assert!(!pixels.is_empty(), "no pixel of the colour");
    let n = pixels.len() as f64;
    (pixels.iter().map(|p| p.0).sum::<f64>() / n, pixels.iter().map(|p| p.1).sum::<f64>() / n)
}

fn vehicle(frame: &[u8]) -> (f64, f64) {
    centroid(&[find(frame, FRONT), find(frame, REAR)].concat())
}

fn yawed(psi: f64) -> Quat {
    Quat::from_axis_angle(&Vec3::z_axis(), psi)
}

#[test]
fn every_element_appears_from_both_cameras() {
    let path: Vec<Vec3> =
        (0..200).map(|i| TAU * f64::from(i) / 199.0).map(|a| Vec3::new(1.8 * a.cos(), 1.8 * a.sin(), 2.0)).collect();
    let mut trail = Trail::new();
    for p in &path[..100] {
        trail.push(*p + Vec3::new(0.0, 0.0, 0.1));
    }
    let mut sc = scene(path[100], Quat::identity(), &path, &trail);
    sc.p_ref = path[110];
    for camera in [Camera::Chase, Camera::Fixed] {
        let frame = draw(&sc, camera);
        assert_eq!(frame.len(), (W * H * 3) as usize);
        for (name, rgb) in [
            ("background", BACKGROUND),
            ("grid", GRID),
            ("shadow", SHADOW),
            ("path", PATH),
            ("reference", REFERENCE),
            ("trail", TRAIL),
            ("front arms", FRONT),
            ("rear arms", REAR),
        ] {
            assert!(!find(&frame, rgb).is_empty(), "{camera:?}: no {name} pixel");
        }
    }
}

#[test]
fn output_is_rgb_of_the_requested_size_in_a_reused_buffer() {
    let (path, trail) = (square(), Trail::new());
    let sc = scene(Vec3::new(0.0, 0.0, 1.0), Quat::identity(), &path, &trail);
    let mut out = vec![7; 10];
    for (w, h) in [(16, 16), (100, 37), (37, 100), (W, H)] {
        render(&sc, Camera::Fixed, w, h, &mut out).expect("renders");
        assert_eq!(out.len(), (w * h * 3) as usize, "{w}x{h}");
    }
    let (ptr, cap) = (out.as_ptr(), out.capacity());
    render(&sc, Camera::Chase, W, H, &mut out).expect("renders");
    assert_eq!((out.as_ptr(), out.capacity()), (ptr, cap), "a repeated size reallocated");
    // Rows run top to bottom: the chase camera looks down on the ground, so the top row is
    // open background and the bottom row crosses the grid.
    let row = |y: u32| &out[(y * W * 3) as usize..((y + 1) * W * 3) as usize];
    assert!(row(0).chunks_exact(3).all(|px| px == BACKGROUND));
    assert!(row(H - 1).chunks_exact(3).any(|px| px != BACKGROUND));
}

#[test]
fn sizes_outside_the_bounds_are_refused_and_leave_out_alone() {
    let (path, trail) = (square(), Trail::new());
    let sc = scene(Vec3::zeros(), Quat::identity(), &path, &trail);
    let mut out = vec![1, 2, 3];
    for (w, h) in [(0, 0), (MIN_SIDE - 1, 100), (100, MIN_SIDE - 1), (MAX_SIDE + 1, MIN_SIDE), (u32::MAX, u32::MAX)] {
        assert_eq!(render(&sc, Camera::Chase, w, h, &mut out), Err(RenderError::Size { width: w, height: h }));
        assert_eq!(out, [1, 2, 3]);
    }
    for (w, h) in [(MIN_SIDE, MIN_SIDE), (MAX_SIDE, MIN_SIDE), (MIN_SIDE, MAX_SIDE)] {
        assert_eq!(render(&sc, Camera::Fixed, w, h, &mut out), Ok(()));
    }
}

#[test]
fn non_finite_scenes_are_refused() {
    let (path, trail) = (square(), Trail::new());
    let good = scene(Vec3::zeros(), Quat::identity(), &path, &trail);
    let mut bad_path = path.clone();
    bad_path[3].y = f64::INFINITY;
    let nan = f64::NAN;
    let cases = [
        ("position", Scene { p: Vec3::new(0.0, nan, 0.0), ..good }),
        ("attitude", Scene { q: Quat::new_unchecked(nalgebra::Quaternion::new(nan, 0.0, 0.0, 0.0)), ..good }),
        ("reference point", Scene { p_ref: Vec3::new(0.0, 0.0, f64::NEG_INFINITY), ..good }),
        ("path", Scene { path: &bad_path, ..good }),
        ("arm geometry", Scene { arm_y: nan, ..good }),
    ];
    for (what, sc) in cases {
        for camera in [Camera::Chase, Camera::Fixed] {
            assert_eq!(render(&sc, camera, W, H, &mut Vec::new()), Err(RenderError::NonFinite { what }));
        }
    }
}

#[test]
fn huge_but_finite_scenes_still_give_a_frame() {
    let path = [Vec3::new(-1e307, 0.0, 0.0), Vec3::new(1e307, 1e307, 1e307), Vec3::new(-1e300, 5.0, -1e308)];
    let mut trail = Trail::new();
    trail.push(Vec3::new(1e308, -1e308, 1e308));
    trail.push(Vec3::zeros());
    let mut sc = scene(Vec3::new(1e300, -1e300, 1e300), yawed(1.0), &path, &trail);
    sc.p_ref = Vec3::new(f64::MAX, f64::MIN, 0.0);
    sc.arm_x = 1e300;
    for camera in [Camera::Chase, Camera::Fixed] {
        assert_eq!(draw(&sc, camera).len(), (W * H * 3) as usize);
    }
}

#[test]
fn fixed_camera_shows_world_x_to_the_right_and_z_up() {
    let (path, trail) = (square(), Trail::new());
    let at = |p: Vec3| vehicle(&draw(&scene(p, Quat::identity(), &path, &trail), Camera::Fixed));
    let (u0, v0) = at(Vec3::new(0.0, 0.0, 1.0));
    let (ux, vx) = at(Vec3::new(0.4, 0.0, 1.0));
    let (uz, vz) = at(Vec3::new(0.0, 0.0, 1.4));
    assert!(ux > u0 + 20.0 && (vx - v0).abs() < 3.0, "+x moved the vehicle from ({u0}, {v0}) to ({ux}, {vx})");
    assert!(vz < v0 - 20.0 && (uz - u0).abs() < 3.0, "+z moved the vehicle from ({u0}, {v0}) to ({uz}, {vz})");
}

#[test]
fn the_front_arms_turn_with_the_yaw() {
    let (path, trail) = (square(), Trail::new());
    // Front colour relative to rear colour, in pixels.
    let front_minus_rear = |psi: f64| {
        let frame = draw(&scene(Vec3::new(0.0, 0.0, 1.0), yawed(psi), &path, &trail), Camera::Fixed);
        let (f, r) = (centroid(&find(&frame, FRONT)), centroid(&find(&frame, REAR)));
        (f.0 - r.0, f.1 - r.1)
    };
    let (du, _) = front_minus_rear(0.0);
    assert!(du > 8.0, "heading +x: front should be right of rear, du = {du}");
    let (du, _) = front_minus_rear(PI);
    assert!(du < -8.0, "heading -x: front should be left of rear, du = {du}");
    // Heading +y points away from the camera, which looks down: the front is higher.
    let (du, dv) = front_minus_rear(FRAC_PI_2);
    assert!(dv < -3.0 && du.abs() < 3.0, "heading +y: front should be above rear, ({du}, {dv})");
}

#[test]
fn the_trail_is_drawn_where_it_is_and_not_when_empty() {
    let path = square();
    let p = Vec3::new(0.6, 0.0, 1.0);
    let empty = Trail::new();
    assert!(find(&draw(&scene(p, Quat::identity(), &path, &empty), Camera::Fixed), TRAIL).is_empty());

    let mut trail = Trail::with_capacity(50);
    for i in 0..200 {
        // Only the last 50 remain: x from -0.8 to -0.3, all left of the image centre.
        trail.push(Vec3::new(-3.0 + 0.01 * f64::from(i) + 0.7, 0.0, 0.6));
    }
    let pixels = find(&draw(&scene(p, Quat::identity(), &path, &trail), Camera::Fixed), TRAIL);
    assert!(pixels.len() > 40, "only {} trail pixels", pixels.len());
    assert!(pixels.iter().all(|&(u, _)| u < 0.5 * f64::from(W)), "trail pixels right of centre");
}

#[test]
fn nothing_behind_the_chase_camera_is_drawn_across_the_frame() {
    let p = Vec3::zeros();
    let view = super::camera::View::chase(&p, W, H);
    // 5 m behind the vehicle and to its left: well behind the eye, which is 2 m behind.
    let behind = Vec3::new(-5.0, 2.0, 1.0);
    assert!(view.project(&behind).is_none());
    let trail = Trail::new();

    // Wholly behind: no path, and no reference marker.
    let path = [behind, behind + Vec3::new(0.0, -4.0, 0.0)];
    let mut sc = scene(p, Quat::identity(), &path, &trail);
    sc.p_ref = behind;
    let frame = draw(&sc, Camera::Chase);
    assert!(find(&frame, PATH).is_empty());
    assert!(find(&frame, REFERENCE).is_empty());

    // From in front on the right (world -y) to behind on the left: the visible part runs from
    // the front point off the left edge. Projected through the eye it would run right.
    let front = Vec3::new(1.0, -0.5, 0.0);
    let path = [front, behind];
    let pixels = find(&draw(&scene(p, Quat::identity(), &path, &trail), Camera::Chase), PATH);
    let [u_front, _] = view.project(&front).expect("in front");
    assert!(pixels.len() > 20, "only {} path pixels", pixels.len());
    assert!(pixels.iter().all(|&(u, _)| u <= u_front + 3.0), "path drawn right of its visible end at u = {u_front}");
    assert!(pixels.iter().any(|&(u, _)| u < 5.0), "the cut line should reach the left edge");
}

#[test]
fn the_chase_camera_follows_the_vehicle() {
    let (path, trail) = (square(), Trail::new());
    for p in [Vec3::new(0.0, 0.0, 1.0), Vec3::new(30.0, -12.0, 4.0)] {
        let (u, v) = vehicle(&draw(&scene(p, yawed(0.3), &path, &trail), Camera::Chase));
        assert!((u - 120.0).abs() < 4.0 && (v - 120.0).abs() < 4.0, "vehicle at {p:?} drawn at ({u}, {v})");
    }
}
