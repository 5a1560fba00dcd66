//! Where the eye is, and how a world point lands on a pixel.

use std::f64::consts::FRAC_PI_3;

use crate::frames::Vec3;

/// Field of view across the shorter side of the frame, rad. Taking the shorter side means a
/// framing computed for one aspect ratio holds for every other.
const FOV: f64 = FRAC_PI_3;
/// The nearest depth drawn, m. A point's projection grows as one over its depth, so anything
/// nearer is cut off rather than drawn at an absurd size.
pub(crate) const NEAR: f64 = 0.05;
/// Chase camera: how far behind (along -x_W) and above the vehicle the eye sits, m.
const CHASE_BACK: f64 = 2.0;
const CHASE_UP: f64 = 1.2;
/// Fixed camera: how steeply it looks down, rad. High enough that a horizontal path opens up
/// into an ellipse, low enough that height still reads.
const FIXED_ELEVATION: f64 = 0.7;
/// Fixed camera: room left around the framed box, as a factor on its radius.
const FIXED_MARGIN: f64 = 1.1;
/// Fixed camera: the smallest radius framed, m, so that a hover (a one-point path) is still seen
/// from a sensible distance.
const MIN_FRAMED_RADIUS: f64 = 1.0;

/// Which viewpoint a frame is drawn from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Camera {
    /// Behind and above the vehicle, following its position and looking at it.
    ///
    /// Its yaw is fixed in the world: it always looks along +x_W, so it is behind a vehicle at
    /// heading 0. A camera that turned with the velocity would spin once per loop of a circle
    /// and have no direction at all in hover; with the world held still, the ground grid shows
    /// the motion and the turning X of the arms shows the heading.
    #[default]
    Chase,
    /// A fixed viewpoint framing the whole reference path, from the bounding box of the path
    /// and the ground under it. It looks along +y_W, down at 40 degrees, so world +x is image
    /// right and world +z is image up.
    Fixed,
}

/// A perspective camera for one frame size.
#[derive(Debug, Clone, Copy)]
pub(crate) struct View {
    eye: Vec3,
    right: Vec3,
    up: Vec3,
    forward: Vec3,
    /// Pixels per unit of (lateral offset / depth).
    focal: f64,
    centre: [f64; 2],
}

impl View {
    /// A camera at `eye` looking along the unit `forward`, which must not be vertical.
    fn new(eye: Vec3, forward: Vec3, width: u32, height: u32) -> Self {
        let right = forward.cross(&Vec3::z()).normalize();
        let up = right.cross(&forward);
        let (w, h) = (f64::from(width), f64::from(height));
        let focal = 0.5 * w.min(h) / (0.5 * FOV).tan();
        Self { eye, right, up, forward, focal, centre: [0.5 * w, 0.5 * h] }
    }

    /// The chase camera for a vehicle at `p`.
    pub(crate) fn chase(p: &Vec3, width: u32, height: u32) -> Self {
        let offset = Vec3::new(-CHASE_BACK, 0.0, CHASE_UP);
        // The direction comes from the constant offset, not from `p - eye`: at large |p| that
        // difference rounds to zero and its direction to NaN.
        Self::new(p + offset, -offset.normalize(), width, height)
    }

    /// The fixed camera framing `path` (or `p_ref` alone when the path is empty) and the ground
    /// under it.
    pub(crate) fn fixed(path: &[Vec3], p_ref: &Vec3, width: u32, height: u32) -> Self {
        let (mut lo, mut hi) = bounds(path.iter().chain(std::iter::once(p_ref))).unwrap_or((*p_ref, *p_ref));
        lo.z = lo.z.min(0.0);
        hi.z = hi.z.max(0.0);
        let centre = 0.5 * (lo + hi);
        let radius = FIXED_MARGIN * (0.5 * (hi - lo).norm()).max(MIN_FRAMED_RADIUS);
        // The distance at which the box's bounding sphere just fits the cone of view.
        let distance = radius / (0.5 * FOV).sin();
        let forward = Vec3::new(0.0, FIXED_ELEVATION.cos(), -FIXED_ELEVATION.sin());
        Self::new(centre - distance * forward, forward, width, height)
    }

    /// Camera coordinates of a world point: x right, y up, z depth along the view.
    fn camera(&self, world: &Vec3) -> Vec3 {
        let d = world - self.eye;
        Vec3::new(d.dot(&self.right), d.dot(&self.up), d.dot(&self.forward))
    }

    /// Pixel coordinates (x right, y down) of a camera point with depth >= `NEAR`.
    fn pixel(&self, c: &Vec3) -> [f64; 2] {
        [self.centre[0] + self.focal * c.x / c.z, self.centre[1] - self.focal * c.y / c.z]
    }

    /// Where a world point lands, or `None` when it is nearer than `NEAR` or behind the eye.
    pub(crate) fn project(&self, world: &Vec3) -> Option<[f64; 2]> {
        let c = self.camera(world);
        (c.z >= NEAR).then(|| self.pixel(&c))
    }

    /// The visible part of a world segment in pixels, cut at the near plane. Projecting a point
    /// behind the eye would mirror it through the image centre and draw a line across the
    /// frame, so the segment is cut in 3D before it is projected.
    pub(crate) fn segment(&self, a: &Vec3, b: &Vec3) -> Option<[[f64; 2]; 2]> {
        let (mut a, mut b) = (self.camera(a), self.camera(b));
        // Written so that a NaN depth counts as behind.
        match (a.z >= NEAR, b.z >= NEAR) {
            (true, true) => {}
            (false, false) => return None,
            (false, true) => a = at_near(&b, &a),
            (true, false) => b = at_near(&a, &b),
        }
        Some([self.pixel(&a), self.pixel(&b)])
    }

    /// The depth of `world` along the view, or `None` when it is nearer than `NEAR`.
    #[cfg(test)]
    pub(crate) fn depth(&self, world: &Vec3) -> Option<f64> {
        let z = self.camera(world).z;
        (z >= NEAR).then_some(z)
    }
}

/// Where the segment from `front` (at depth >= `NEAR`) to `behind` (nearer) crosses the near
/// plane, in camera coordinates.
fn at_near(front: &Vec3, behind: &Vec3) -> Vec3 {
    let t = (front.z - NEAR) / (front.z - behind.z);
    let mut c = front + (behind - front) * t;
    // Rounding must not leave the cut point behind the plane.
    c.z = NEAR;
    c
}

/// The axis-aligned box of `points`, `None` when there are none.
pub(crate) fn bounds<'p>(points: impl IntoIterator<Item = &'p Vec3>) -> Option<(Vec3, Vec3)> {
    points.into_iter().fold(None, |acc, p| match acc {
        None => Some((*p, *p)),
        Some((lo, hi)) => Some((lo.inf(p), hi.sup(p))),
    })
}

#[cfg(test)]
mod tests {
    use std::f64::consts::TAU;

    use super::*;

    fn circle(n: usize) -> Vec<Vec3> {
        (0..n)
            .map(|i| {
                let a = TAU * i as f64 / n as f64;
                Vec3::new(1.8 * a.cos(), 1.8 * a.sin(), 2.0)
            })
            .collect()
    }

    #[test]
    fn chase_camera_centres_the_vehicle_wherever_it_is() {
        for p in [Vec3::zeros(), Vec3::new(3.0, -40.0, 7.5), Vec3::new(1e6, 1e6, -3.0)] {
            let view = View::chase(&p, 200, 100);
            let [u, v] = view.project(&p).expect("the vehicle is in front");
            assert!((u - 100.0).abs() < 1e-6 && (v - 50.0).abs() < 1e-6, "{p:?} lands at ({u}, {v})");
        }
    }

    #[test]
    fn fixed_camera_frames_the_whole_path_for_any_aspect() {
        let path = circle(64);
        let mut lemniscate = path.clone();
        for p in &mut lemniscate {
            p.x *= 6.0;
            p.y = 0.5 * p.y * p.x.signum() + 10.0;
        }
        for path in [path, lemniscate] {
            for (w, h) in [(480, 480), (640, 120), (100, 900)] {
                let view = View::fixed(&path, &path[0], w, h);
                let (mut umin, mut umax, mut vmin, mut vmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
                for p in &path {
                    let [u, v] = view.project(p).expect("in front");
                    assert!(u >= 0.0 && u <= f64::from(w) && v >= 0.0 && v <= f64::from(h), "({u}, {v}) off {w}x{h}");
                    (umin, umax, vmin, vmax) = (umin.min(u), umax.max(u), vmin.min(v), vmax.max(v));
                }
                // Framed, not lost in the distance: the path fills a fair part of the shorter side.
                let side = f64::from(w.min(h));
                assert!((umax - umin).max(vmax - vmin) > 0.4 * side, "path spans too little of {w}x{h}");
            }
        }
    }

    #[test]
    fn fixed_camera_has_world_x_right_and_z_up() {
        let path = circle(16);
        let view = View::fixed(&path, &path[0], 300, 300);
        let o = Vec3::new(0.0, 0.0, 1.0);
        let [u0, v0] = view.project(&o).expect("in front");
        let [ux, vx] = view.project(&(o + Vec3::x() * 0.5)).expect("in front");
        let [uz, vz] = view.project(&(o + Vec3::z() * 0.5)).expect("in front");
        assert!(ux > u0 + 10.0 && (vx - v0).abs() < 1e-9, "+x should go right");
        assert!(vz < v0 - 10.0 && (uz - u0).abs() < 1e-9, "+z should go up");
    }

    #[test]
    fn a_segment_into_the_back_is_cut_at_the_near_plane_on_its_own_side() {
        let p = Vec3::zeros();
        let view = View::chase(&p, 200, 200);
        let eye = Vec3::new(-CHASE_BACK, 0.0, CHASE_UP);
        // In front and to the right (world -y), then behind the eye and to the left.
        let front = Vec3::new(1.0, -0.5, 0.0);
        let behind = eye + Vec3::new(-3.0, 2.0, 0.0);
        assert!(view.depth(&behind).is_none());
        let [a, b] = view.segment(&front, &behind).expect("part is visible");
        assert_eq!(Some(a), view.project(&front));
        // The line heads left, off the frame: a projection through the eye would flip it right.
        assert!(a[0] > 100.0 && b[0] < -100.0, "cut segment {a:?} -> {b:?}");
        assert!(view.segment(&behind, &(behind + Vec3::y())).is_none());
        let nan = Vec3::new(f64::NAN, 0.0, 0.0);
        assert!(view.segment(&nan, &nan).is_none());
    }
}
