//! Logs a flight at the control rate. Records are buffered and sent as columns, which costs
//! far less per step than one log call per entity: every `FLUSH_EVERY` steps, or sooner when
//! `FLUSH_AFTER` of wall time has passed so that a live viewer stays current.

use anyhow::{Result, anyhow};
use quadzen_sim::{StepRecord, VehicleParams, trajectory::Reference};
use rerun::{RecordingStream, TimeColumn};

use super::{entities, vehicle_model};

/// Steps buffered before they are sent. rerun's cost is mostly per chunk (compression,
/// allocation), so large chunks are cheap: measured in `docs/benchmarks.md`.
const FLUSH_EVERY: usize = 1024;
/// Longest a step waits in the buffer, wall time.
const FLUSH_AFTER: std::time::Duration = std::time::Duration::from_millis(100);
/// Arrow lengths per unit: thrust per m/s^2, velocity per m/s, drag per m/s^2.
const THRUST_SCALE: f32 = 0.03;
const VELOCITY_SCALE: f32 = 0.15;
const DRAG_SCALE: f32 = 0.3;

/// One time series: its plot group, its name, whether it is drawn dimmed (the achieved value
/// beside the commanded one), and how to read it from a step and its reward.
struct Series {
    group: &'static str,
    name: &'static str,
    dim: bool,
    value: fn(&StepRecord, f32) -> f64,
}

const fn series(group: &'static str, name: &'static str, dim: bool, value: fn(&StepRecord, f32) -> f64) -> Series {
    Series { group, name, dim, value }
}

/// Every plotted series, as `docs/viewer.md` lists them.
const SERIES: [Series; 17] = [
    series("error", "norm", false, |r, _| r.e_p),
    series("error", "x", true, |r, _| r.p.x - r.p_ref.x),
    series("error", "y", true, |r, _| r.p.y - r.p_ref.y),
    series("error", "z", true, |r, _| r.p.z - r.p_ref.z),
    series("thrust", "c_cmd", false, |r, _| r.command.c_cmd),
    series("thrust", "c", true, |r, _| r.c),
    series("rates", "x_des", false, |r, _| r.command.w_des.x),
    series("rates", "y_des", false, |r, _| r.command.w_des.y),
    series("rates", "z_des", false, |r, _| r.command.w_des.z),
    series("rates", "x", true, |r, _| r.w.x),
    series("rates", "y", true, |r, _| r.w.y),
    series("rates", "z", true, |r, _| r.w.z),
    series("rotors", "f0", false, |r, _| r.rotor_thrust[0]),
    series("rotors", "f1", false, |r, _| r.rotor_thrust[1]),
    series("rotors", "f2", false, |r, _| r.rotor_thrust[2]),
    series("rotors", "f3", false, |r, _| r.rotor_thrust[3]),
    series("reward", "reward", false, |_, w| f64::from(w)),
];

/// Names of the `sim_time` and `episode` timelines.
pub const SIM_TIME: &str = "sim_time";
pub const EPISODE: &str = "episode";

/// The colours of runs without a fixed one, taken in turn.
const PALETTE: [[u8; 3]; 6] =
    [[44, 160, 44], [148, 103, 189], [140, 86, 75], [227, 119, 194], [23, 190, 207], [188, 189, 34]];

/// Colours of the paper's Fig. 4-7: no drag blue, circle-identified (and `fly`'s drag-aware)
/// red, lemniscate yellow. Other runs take palette slot `slot`.
pub fn color_for(run: &str, slot: usize) -> [u8; 3] {
    match run {
        "no-drag" => [31, 119, 180],
        "circle-id" | "drag-aware" => [214, 39, 40],
        "lemniscate-id" => [230, 171, 2],
        _ => PALETTE[slot % PALETTE.len()],
    }
}

/// A palette slot that depends on `name` only (FNV-1a), so runs named by separate handles,
/// each with one env, do not all take the first colour, and a name keeps its colour.
pub fn name_slot(name: &str) -> usize {
    let hash = name.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3));
    (hash % PALETTE.len() as u64) as usize
}

fn err(what: &'static str) -> impl Fn(rerun::RecordingStreamError) -> anyhow::Error {
    move |e| anyhow!("rerun: logging {what}: {e}")
}

/// Static parts of a scene: axes convention and the whole reference path.
pub fn log_scene(rec: &RecordingStream, scene: &str, reference: &Reference, duration: f64) -> Result<()> {
    rec.log_static(entities::WORLD, &rerun::ViewCoordinates::RIGHT_HAND_Z_UP()).map_err(err("world"))?;
    let n = ((duration * 100.0).ceil() as usize).clamp(2, 20_000);
    let path: Vec<[f32; 3]> = (0..n)
        .map(|k| {
            let p = reference.sample(duration * k as f64 / (n - 1) as f64).p;
            [p.x as f32, p.y as f32, p.z as f32]
        })
        .collect();
    rec.log_static(
        entities::reference_path(scene),
        &rerun::LineStrips3D::new([path]).with_colors([rerun::Color::from_rgb(20, 20, 20)]).with_radii([0.006]),
    )
    .map_err(err("the reference path"))?;
    rec.log_static(
        entities::reference_point(scene),
        &rerun::Points3D::update_fields().with_colors([rerun::Color::from_rgb(0, 0, 0)]).with_radii([0.03]),
    )
    .map_err(err("the reference point"))?;
    Ok(())
}

/// One run's logger.
pub struct FlightLogger {
    rec: RecordingStream,
    scene: String,
    run: String,
    color: [u8; 3],
    log_reference_point: bool,
    buf: Vec<(StepRecord, f32)>,
    /// The last trail point sent, so the next segment joins it.
    trail_end: Option<[f32; 3]>,
    /// Trail segments sent this episode.
    segments: usize,
    /// Simulated time of the last step sent.
    last_t: Option<f64>,
    /// Wall time of the last flush (only to bound a live viewer's delay).
    last_flush: std::time::Instant,
    /// Log every `every`-th step.
    every: usize,
    /// Steps pushed so far.
    pushed: usize,
    /// The first error met by `record`.
    error: Option<anyhow::Error>,
    episode: i64,
}

impl FlightLogger {
    /// A logger for `run` in `scene`; logs the vehicle model and the series styles.
    /// `log_reference_point`: whether this run draws the moving reference point (one per scene).
    pub fn new(
        rec: &RecordingStream,
        scene: &str,
        run: &str,
        color: [u8; 3],
        vehicle: &VehicleParams,
        log_reference_point: bool,
    ) -> Result<Self> {
        vehicle_model::log(rec, &entities::vehicle(scene, run), vehicle, color)?;
        let c = rerun::Color::from_rgb(color[0], color[1], color[2]);
        let dim = rerun::Color::from_unmultiplied_rgba(color[0], color[1], color[2], 120);
        for x in &SERIES {
            rec.log_static(
                entities::series(scene, x.group, run, x.name),
                &rerun::SeriesLines::new()
                    .with_colors([if x.dim { dim } else { c }])
                    .with_names([format!("{run} {}", x.name)]),
            )
            .map_err(err("series styles"))?;
        }
        for (name, col) in [("thrust", [240, 130, 20]), ("velocity", [20, 160, 60]), ("drag", [160, 30, 160])] {
            rec.log_static(
                entities::arrow(scene, run, name),
                &rerun::Arrows3D::update_fields().with_colors([rerun::Color::from_rgb(col[0], col[1], col[2])]),
            )
            .map_err(err("arrow styles"))?;
        }
        Ok(Self {
            rec: rec.clone(),
            scene: scene.into(),
            run: run.into(),
            color,
            log_reference_point,
            buf: Vec::with_capacity(256),
            trail_end: None,
            segments: 0,
            last_t: None,
            last_flush: std::time::Instant::now(),
            every: 1,
            pushed: 0,
            error: None,
            episode: 0,
        })
    }

    /// As `push`, for callers that keep flying when logging fails: the first error is kept
    /// (and logging stops) until `finish` reports it.
    pub fn record(&mut self, record: &StepRecord, reward: f32) {
        if self.error.is_none()
            && let Err(e) = self.push(record, reward)
        {
            self.error = Some(e);
        }
    }

    /// Sends what is buffered, and reports the first error `record` kept.
    pub fn finish(mut self) -> Result<()> {
        match self.error.take() {
            Some(e) => Err(e),
            None => self.flush(),
        }
    }

    /// Logs only every `every`-th step pushed (1: all, at the control rate).
    pub fn with_every(mut self, every: u32) -> Self {
        self.every = every.max(1) as usize;
        self
    }

    /// Buffers one control step (and its reward; 0 outside RL).
    pub fn push(&mut self, record: &StepRecord, reward: f32) -> Result<()> {
        self.pushed += 1;
        if !(self.pushed - 1).is_multiple_of(self.every) {
            return Ok(());
        }
        self.buf.push((*record, reward));
        if self.buf.len() >= FLUSH_EVERY || self.last_flush.elapsed() >= FLUSH_AFTER { self.flush() } else { Ok(()) }
    }

    /// Starts a new episode: flushes, and clears the old episode's trail from the view.
    pub fn new_episode(&mut self) -> Result<()> {
        self.flush()?;
        self.episode += 1;
        if let Some(last) = self.last_t {
            self.rec.set_duration_secs(SIM_TIME, last);
            self.rec.set_time_sequence(EPISODE, self.episode);
            self.rec
                .log(entities::trail(&self.scene, &self.run), &rerun::Clear::recursive())
                .map_err(err("clearing the trail"))?;
        }
        self.trail_end = None;
        self.segments = 0;
        Ok(())
    }

    /// Sends what is buffered.
    pub fn flush(&mut self) -> Result<()> {
        self.last_flush = std::time::Instant::now();
        if self.buf.is_empty() {
            return Ok(());
        }
        let (scene, run) = (self.scene.as_str(), self.run.as_str());
        let n = self.buf.len();
        let times = || {
            [
                TimeColumn::new_duration_secs(SIM_TIME, self.buf.iter().map(|(r, _)| r.t)),
                TimeColumn::new_sequence(EPISODE, std::iter::repeat_n(self.episode, n)),
            ]
        };
        let v3 = |v: &quadzen_sim::frames::Vec3, k: f32| [k * v.x as f32, k * v.y as f32, k * v.z as f32];
        let positions: Vec<[f32; 3]> = self.buf.iter().map(|(r, _)| v3(&r.p, 1.0)).collect();

        let quats = self.buf.iter().map(|(r, _)| {
            let q = r.q.quaternion();
            rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32])
        });
        let transform = rerun::Transform3D::update_fields()
            .with_many_translation(positions.iter().copied())
            .with_many_quaternion(quats)
            .columns_of_unit_batches()
            .map_err(|e| anyhow!("rerun: vehicle pose columns: {e}"))?;
        self.rec.send_columns(entities::vehicle(scene, run), times(), transform).map_err(err("the vehicle pose"))?;

        if self.log_reference_point {
            let refs = rerun::Points3D::update_fields()
                .with_positions(self.buf.iter().map(|(r, _)| v3(&r.p_ref, 1.0)))
                .columns_of_unit_batches()
                .map_err(|e| anyhow!("rerun: reference columns: {e}"))?;
            self.rec.send_columns(entities::reference_point(scene), times(), refs).map_err(err("the reference"))?;
        }

        let arrows: [(&str, Vec<[f32; 3]>); 3] = [
            (
                "thrust",
                self.buf
                    .iter()
                    .map(|(r, _)| v3(&(r.q * quadzen_sim::frames::Vec3::z()), THRUST_SCALE * r.c as f32))
                    .collect(),
            ),
            ("velocity", self.buf.iter().map(|(r, _)| v3(&r.v, VELOCITY_SCALE)).collect()),
            ("drag", self.buf.iter().map(|(r, _)| v3(&r.drag, DRAG_SCALE)).collect()),
        ];
        for (name, vectors) in arrows {
            let cols = rerun::Arrows3D::update_fields()
                .with_vectors(vectors)
                .with_origins(positions.iter().copied())
                .columns_of_unit_batches()
                .map_err(|e| anyhow!("rerun: arrow columns: {e}"))?;
            self.rec.send_columns(entities::arrow(scene, run, name), times(), cols).map_err(err("arrows"))?;
        }

        for x in &SERIES {
            let cols = rerun::Scalars::new(self.buf.iter().map(|(r, w)| (x.value)(r, *w)))
                .columns_of_unit_batches()
                .map_err(|e| anyhow!("rerun: scalar columns: {e}"))?;
            self.rec
                .send_columns(entities::series(scene, x.group, run, x.name), times(), cols)
                .map_err(err("plots"))?;
        }

        // The trail goes out in segments, one entity each, so that every flush sends only
        // its own points: re-sending the whole trail would cost O(n^2) over a flight.
        let mut segment = Vec::with_capacity(n + 1);
        segment.extend(self.trail_end);
        segment.extend(positions.iter().copied());
        self.trail_end = positions.last().copied();
        if let Some((last, _)) = self.buf.last() {
            self.last_t = Some(last.t);
            self.rec.set_duration_secs(SIM_TIME, last.t);
            self.rec.set_time_sequence(EPISODE, self.episode);
            let c = rerun::Color::from_rgb(self.color[0], self.color[1], self.color[2]);
            let path = format!("{}/{}", entities::trail(scene, run), self.segments);
            self.rec
                .log(path, &rerun::LineStrips3D::new([segment]).with_colors([c]).with_radii([0.008]))
                .map_err(err("the trail"))?;
            self.segments += 1;
        }
        self.buf.clear();
        Ok(())
    }
}

impl Drop for FlightLogger {
    fn drop(&mut self) {
        if let Err(e) = self.flush() {
            tracing::warn!("{e}");
        }
    }
}
