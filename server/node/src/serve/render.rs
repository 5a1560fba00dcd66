//! `render`: frames of a handle's envs for gymnasium's `rgb_array`, drawn on the server by the
//! core's software rasterizer. Nothing is kept for a handle until it first asks for a frame;
//! from then on each rendered env keeps a bounded trail of its positions.

use quadzen_sim::env::{BatchOutput, TrackEnv, TrackEnvBatch};
use quadzen_sim::frames::Vec3;
use quadzen_sim::render::{Camera, Scene, Trail};

/// Most envs of one handle that keep a trail (each costs a trail's memory and a push a step).
pub const MAX_RENDERED_ENVS: usize = 16;
/// Points of the reference polyline: enough for a smooth lemniscate at 1024 px.
const PATH_POINTS: usize = 400;

/// One rendered env: its episode's reference, sampled once, and its trail.
struct Rendered {
    env: usize,
    path: Vec<Vec3>,
    trail: Trail,
}

/// What a handle keeps once it renders.
#[derive(Default)]
pub struct Frames {
    rendered: Vec<Rendered>,
    /// The last frame's pixels, reused.
    pixels: Vec<u8>,
}

/// The reference of `env`'s episode (randomised scenarios draw one per episode).
fn sample_path(env: &TrackEnv) -> Vec<Vec3> {
    let duration = env.scenario().warmup() + env.scenario().duration();
    let reference = env.flight().reference();
    (0..=PATH_POINTS).map(|k| reference.sample(duration * k as f64 / PATH_POINTS as f64).p).collect()
}

impl Frames {
    /// Draws env `env` of `batch` (width x height x 3 bytes of RGB).
    pub fn draw(
        &mut self,
        batch: &TrackEnvBatch,
        env: usize,
        width: u32,
        height: u32,
        camera: Camera,
    ) -> Result<&[u8], String> {
        let Some(track) = batch.envs().get(env) else {
            return Err(format!("env {env} does not exist in a handle of {} envs", batch.len()));
        };
        let k = match self.rendered.iter().position(|r| r.env == env) {
            Some(k) => k,
            None if self.rendered.len() < MAX_RENDERED_ENVS => {
                let mut trail = Trail::default();
                trail.push(track.flight().plant().state().p);
                self.rendered.push(Rendered { env, path: sample_path(track), trail });
                self.rendered.len() - 1
            }
            None => return Err(format!("at most {MAX_RENDERED_ENVS} envs of one handle may be rendered")),
        };
        let r = &self.rendered[k];
        let flight = track.flight();
        let state = flight.plant().state();
        let vehicle = &flight.plant().params().vehicle;
        let scene = Scene {
            p: state.p,
            q: state.q,
            p_ref: flight.reference_now().p,
            path: &r.path,
            trail: &r.trail,
            arm_x: vehicle.arm_x,
            arm_y: vehicle.arm_y,
        };
        quadzen_sim::render::render(&scene, camera, width, height, &mut self.pixels).map_err(|e| e.to_string())?;
        Ok(&self.pixels)
    }

    /// Extends the rendered envs' trails after a step or a reset; a reset starts a new trail
    /// and a new reference.
    pub fn after(&mut self, batch: &TrackEnvBatch, out: &BatchOutput) {
        for r in &mut self.rendered {
            let Some(track) = batch.envs().get(r.env) else { continue };
            if out.reset_mask.get(r.env).copied() == Some(1) {
                r.trail.clear();
                r.path = sample_path(track);
            }
            r.trail.push(track.flight().plant().state().p);
        }
    }
}

/// The camera of a request's code.
pub fn camera(code: u8) -> Result<Camera, String> {
    match quadzen_protocol::Camera::from_code(code) {
        Some(quadzen_protocol::Camera::Chase) => Ok(Camera::Chase),
        Some(quadzen_protocol::Camera::Fixed) => Ok(Camera::Fixed),
        None => Err(format!("camera = {code}: allowed {}", quadzen_protocol::Camera::allowed())),
    }
}
