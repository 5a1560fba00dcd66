//! What a frame shows, and in what order it is drawn.

use super::camera::{Camera, bounds};
use super::draw::{Canvas, Pen, Rgb};
use super::error::RenderError;
use super::trail::Trail;
use crate::frames::{Quat, Vec3};

/// Light warm grey: dark and coloured lines stand out on it.
pub(crate) const BACKGROUND: Rgb = [244, 244, 238];
pub(crate) const GRID: Rgb = [206, 206, 200];
/// The vehicle's shadow on the ground and its drop line.
pub(crate) const SHADOW: Rgb = [160, 160, 155];
pub(crate) const PATH: Rgb = [60, 110, 210];
pub(crate) const REFERENCE: Rgb = [20, 160, 60];
pub(crate) const TRAIL: Rgb = [240, 140, 20];
/// The front arms and rotors (+x_B), so that the heading reads.
pub(crate) const FRONT: Rgb = [220, 30, 30];
pub(crate) const REAR: Rgb = [40, 40, 48];

/// Stroke widths and radii in pixels of a 480-pixel frame; they scale with the frame.
const GRID_WIDTH: f32 = 1.0;
const PATH_WIDTH: f32 = 1.0;
const TRAIL_WIDTH: f32 = 3.0;
const ARM_WIDTH: f32 = 3.0;
const ROTOR_WIDTH: f32 = 1.5;
const SHADOW_WIDTH: f32 = 2.0;
const REFERENCE_RADIUS: f32 = 5.0;
const REFERENCE_WIDTH: f32 = 2.0;

/// Rotor disc radius as a fraction of the shorter arm, so neighbouring discs do not overlap.
const ROTOR_RADIUS: f64 = 0.8;
/// Sides of the polygon a rotor disc is drawn as.
const ROTOR_SIDES: usize = 16;

/// Ground grid spacing, m, unless that would take more than `MAX_GRID_LINES` lines a side.
const GRID_SPACING: f64 = 1.0;
/// A bound on the grid's cost, whatever the path's extent.
const MAX_GRID_LINES: f64 = 64.0;
/// Chase camera: how far the grid reaches around the vehicle, m.
const CHASE_GRID_REACH: f64 = 8.0;
/// Fixed camera: how far the grid reaches beyond the path, m.
const FIXED_GRID_MARGIN: f64 = 1.0;

/// Everything one frame shows. All positions are world coordinates, m.
#[derive(Debug, Clone, Copy)]
pub struct Scene<'a> {
    /// The vehicle's true position.
    pub p: Vec3,
    /// The vehicle's true attitude, world from body.
    pub q: Quat,
    /// The reference point now.
    pub p_ref: Vec3,
    /// The reference path as a polyline, sampled once by the caller. The fixed camera frames
    /// it; drawing time grows with its length.
    pub path: &'a [Vec3],
    /// The vehicle's past positions.
    pub trail: &'a Trail,
    /// Half the distance between front and rear rotors, m ([`VehicleParams::arm_x`]).
    ///
    /// [`VehicleParams::arm_x`]: crate::VehicleParams::arm_x
    pub arm_x: f64,
    /// Half the distance between left and right rotors, m ([`VehicleParams::arm_y`]).
    ///
    /// [`VehicleParams::arm_y`]: crate::VehicleParams::arm_y
    pub arm_y: f64,
}

impl Scene<'_> {
    /// Refuses NaN and infinities; the trail holds none by construction.
    pub(crate) fn validate(&self) -> Result<(), RenderError> {
        fn finite<'v>(values: impl IntoIterator<Item = &'v f64>, what: &'static str) -> Result<(), RenderError> {
            if values.into_iter().all(|x| x.is_finite()) { Ok(()) } else { Err(RenderError::NonFinite { what }) }
        }
        finite(self.p.iter(), "position")?;
        finite(self.q.coords.iter(), "attitude")?;
        finite(self.p_ref.iter(), "reference point")?;
        finite(self.path.iter().flat_map(|p| p.iter()), "path")?;
        finite([&self.arm_x, &self.arm_y], "arm geometry")
    }

    /// Paints the scene back to front: ground, then what floats above it, then the vehicle.
    pub(crate) fn draw(&self, canvas: &mut Canvas<'_>, camera: Camera) {
        self.grid(canvas, camera);

        // Shadow: the arms cast straight down, and a drop line from the body to the ground.
        let ground = |p: &Vec3| Vec3::new(p.x, p.y, 0.0);
        let rotors = self.rotors();
        for r in &rotors {
            canvas.segment(&ground(&self.p), &ground(r));
        }
        canvas.segment(&self.p, &ground(&self.p));
        canvas.stroke(SHADOW, SHADOW_WIDTH, Pen::Crisp);

        // The thin path over the wider trail, so that both show where the flight tracks well.
        canvas.polyline(self.trail.iter());
        canvas.stroke(TRAIL, TRAIL_WIDTH, Pen::Crisp);
        canvas.polyline(self.path);
        canvas.stroke(PATH, PATH_WIDTH, Pen::Crisp);

        // Rear first, so the front arms stay on top where they cross.
        let radius = ROTOR_RADIUS * self.arm_x.abs().min(self.arm_y.abs());
        let (front, rear) = rotors.split_at(2);
        for (group, colour) in [(rear, REAR), (front, FRONT)] {
            for r in group {
                canvas.segment(&self.p, r);
            }
            canvas.stroke(colour, ARM_WIDTH, Pen::Smooth);
            for r in group {
                let rim: [Vec3; ROTOR_SIDES + 1] = std::array::from_fn(|k| {
                    let a = std::f64::consts::TAU * k as f64 / ROTOR_SIDES as f64;
                    r + self.q * Vec3::new(radius * a.cos(), radius * a.sin(), 0.0)
                });
                canvas.polyline(&rim);
            }
            canvas.stroke(colour, ROTOR_WIDTH, Pen::Smooth);
        }

        // Last, as a ring: on a tracking flight it sits on the vehicle, which would hide a dot.
        canvas.ring(&self.p_ref, REFERENCE, REFERENCE_RADIUS, REFERENCE_WIDTH);
    }

    /// The rotor centres in the world: the two front ones (+x_B) first.
    fn rotors(&self) -> [Vec3; 4] {
        [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)]
            .map(|(sx, sy)| self.p + self.q * Vec3::new(sx * self.arm_x, sy * self.arm_y, 0.0))
    }

    /// Thin lines on z = 0 at whole multiples of the spacing, around the vehicle for the chase
    /// camera and around the path for the fixed one.
    fn grid(&self, canvas: &mut Canvas<'_>, camera: Camera) {
        let (lo, hi) = match camera {
            Camera::Chase => {
                let reach = Vec3::new(CHASE_GRID_REACH, CHASE_GRID_REACH, 0.0);
                (self.p - reach, self.p + reach)
            }
            Camera::Fixed => {
                let (lo, hi) = bounds(self.path.iter().chain([&self.p_ref])).unwrap_or((self.p_ref, self.p_ref));
                let margin = Vec3::new(FIXED_GRID_MARGIN, FIXED_GRID_MARGIN, 0.0);
                (lo - margin, hi + margin)
            }
        };
        let extent = (hi.x - lo.x).max(hi.y - lo.y);
        if !extent.is_finite() {
            return;
        }
        // Coarser by powers of ten when the area is large, so the cost stays bounded.
        let spacing = GRID_SPACING * 10f64.powf((extent / (GRID_SPACING * MAX_GRID_LINES)).log10().ceil().max(0.0));
        let (i0, i1) = ((lo.x / spacing).floor(), (hi.x / spacing).ceil());
        let (j0, j1) = ((lo.y / spacing).floor(), (hi.y / spacing).ceil());
        let (x0, x1, y0, y1) = (i0 * spacing, i1 * spacing, j0 * spacing, j1 * spacing);
        // Counted in integers: at huge coordinates adding the spacing to a float would not
        // move it, and a float loop would never end.
        let lines = |from: f64, to: f64| 0..=((to - from).clamp(0.0, MAX_GRID_LINES + 2.0) as u32);
        for k in lines(i0, i1) {
            let x = (i0 + f64::from(k)) * spacing;
            canvas.segment(&Vec3::new(x, y0, 0.0), &Vec3::new(x, y1, 0.0));
        }
        for k in lines(j0, j1) {
            let y = (j0 + f64::from(k)) * spacing;
            canvas.segment(&Vec3::new(x0, y, 0.0), &Vec3::new(x1, y, 0.0));
        }
        canvas.stroke(GRID, GRID_WIDTH, Pen::Crisp);
    }
}
