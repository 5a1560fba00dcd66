//! `quadzen fly`: one flight, its Table I statistics, optionally a CSV log.

use std::fs::File;
use std::io::{BufWriter, Write};

use anyhow::{Context, Result};
use quadzen_sim::scenario::ControllerVariant;
use quadzen_sim::{FlightReport, SpeedBins, scenario::Scenario};

use crate::cli::FlyArgs;
use crate::csv_log;
use crate::scenarios;
use crate::speed_table;
use crate::viz;

pub fn exec(args: &FlyArgs) -> Result<()> {
    let mut scenario = scenarios::load(&args.scenario)?;
    if args.controller.is_some() || args.drag.is_some() {
        let variant = args.controller.map_or(ControllerVariant::DragAware, Into::into);
        scenario.set_controller(variant, args.drag);
    }
    let mut csv = match &args.csv {
        Some(path) => {
            let mut w = BufWriter::new(File::create(path).with_context(|| format!("creating {}", path.display()))?);
            writeln!(w, "{}", csv_log::HEADER)?;
            Some((w, path))
        }
        None => None,
    };
    let mut bins = SpeedBins::default();
    let mut io_error = None;
    let mut logger = match &args.viewer.rerun {
        Some(sink) => match viz::open(sink, "quadzen fly", None)? {
            Some(rec) => {
                let run = run_label(&scenario);
                viz::log_scene(&rec, scenario.name(), scenario.reference(), scenario.warmup() + scenario.duration())?;
                viz::send_blueprint(&rec, &[scenario.name().to_string()])?;
                let color = viz::color_for(&run, 0);
                Some(
                    viz::FlightLogger::new(&rec, scenario.name(), &run, color, &scenario.plant().vehicle, true)?
                        .with_every(args.viewer.rerun_every),
                )
            }
            None => None,
        },
        None => None,
    };
    let report = quadzen_sim::fly(&scenario, |rec, measured| {
        if let Some(l) = logger.as_mut() {
            l.record(rec, 0.0);
        }
        if let Some((w, _)) = csv.as_mut()
            && io_error.is_none()
            && let Err(e) = csv_log::write_row(w, rec)
        {
            io_error = Some(e);
        }
        if measured {
            bins.push(rec.v_ref.norm(), rec.e_p);
        }
    });
    if let Some(l) = logger.take() {
        l.finish()?;
    }
    if let Some((mut w, path)) = csv {
        if let Some(e) = io_error {
            return Err(e).with_context(|| format!("writing {}", path.display()));
        }
        w.flush().with_context(|| format!("writing {}", path.display()))?;
    }
    if args.json {
        let value = serde_json::json!({
            "scenario": scenario.name(),
            "controller": controller_label(&scenario),
            "max_cm": measured(&report, report.tracking.max),
            "std_cm": measured(&report, report.tracking.std),
            "rmse_cm": report.e_a().map(|e| 100.0 * e),
            "samples": report.tracking.samples,
            "crash": report.crash,
            "randomized": report.randomized.then(|| drawn(&scenario)),
            "warnings": scenario.warnings(),
        });
        println!("{value}");
    } else {
        print_report(&scenario, &report);
        if report.randomized {
            println!("randomized {}", drawn(&scenario).join(", "));
        }
        print_warnings(&scenario);
        if scenario.path().ramps() {
            println!("\nE_a by reference speed (P Fig. 6-7):");
            speed_table::print(&[("cm", &bins)]);
        }
    }
    Ok(())
}

/// What `[env.randomize]` drew for the flight (`quadzen_sim::fly` flies the draw for the
/// scenario's seed), each against the scenario's value.
fn drawn(s: &Scenario) -> Vec<String> {
    let flight = quadzen_sim::env::episode_flight(s, s.seed());
    let (was, now) = (s.plant(), flight.plant().params());
    let mut out = vec![format!("[env.randomize] drawn for seed {}", s.seed())];
    let mut item = |name: &str, a: String, b: String| {
        if a != b {
            out.push(format!("{name} {b} (scenario {a})"));
        }
    };
    item("mass", format!("{:.4} kg", was.vehicle.mass), format!("{:.4} kg", now.vehicle.mass));
    item("drag", format!("{:.4?}", was.drag), format!("{:.4?}", now.drag));
    item("kh", format!("{:.5}", was.kh), format!("{:.5}", now.kh));
    item(
        "motor time constant",
        format!("{:.4} s", was.vehicle.motor_time_constant),
        format!("{:.4} s", now.vehicle.motor_time_constant),
    );
    item("latency", format!("{:.4} s", was.latency), format!("{:.4} s", now.latency));
    item("mean wind", format!("{:.3?} m/s", was.wind.mean), format!("{:.3?} m/s", now.wind.mean));
    let speed = |r: &quadzen_sim::trajectory::Reference| format!("{:.3} m/s", r.sample(s.warmup()).v.norm());
    item("reference speed at the warm-up's end", speed(s.reference()), speed(flight.reference()));
    out
}

/// The scenario's warnings (`Scenario::warnings`): what is legal in it but will not fly.
pub fn print_warnings(s: &Scenario) {
    for w in s.warnings() {
        println!("warning    {}: {w}", s.name());
    }
}

/// The run's name in the viewer: the controller variant.
pub fn run_label(s: &Scenario) -> String {
    match s.variant() {
        ControllerVariant::NoDrag => "no-drag".into(),
        ControllerVariant::DragAware => "drag-aware".into(),
    }
}

pub fn controller_label(s: &Scenario) -> String {
    match s.variant() {
        ControllerVariant::NoDrag => "no-drag".into(),
        ControllerVariant::DragAware => {
            let d = s.controller().drag;
            format!("drag-aware (dx {}, dy {}, dz {}, kh {})", d.dx, d.dy, d.dz, d.kh)
        }
    }
}

/// A statistic of the measured window in cm, or `None` (JSON null) when nothing was measured.
pub fn measured(r: &FlightReport, metres: f64) -> Option<f64> {
    (r.tracking.samples > 0).then_some(100.0 * metres)
}

/// `E_a` as a table cell: a crashed flight has none (it would rank first otherwise).
pub fn e_a_cell(r: &FlightReport) -> String {
    r.e_a().map_or("crashed".to_string(), |e| format!("{:.2}", 100.0 * e))
}

fn print_report(s: &Scenario, r: &FlightReport) {
    println!("scenario   {}  ({})", s.name(), s.description());
    println!("controller {}", controller_label(s));
    let cm = |x: Option<f64>| x.map_or("—".to_string(), |v| format!("{v:.2} cm"));
    println!(
        "max |E_p| {:>10}   std |E_p| {:>9}   E_a {:>10}   over {} measured control cycles",
        cm(measured(r, r.tracking.max)),
        cm(measured(r, r.tracking.std)),
        r.e_a().map_or("none".to_string(), |e| format!("{:.2} cm", 100.0 * e)),
        r.tracking.samples
    );
    match r.crash {
        None => println!("crash      none"),
        Some(c) => println!("crash      {c} after {} control steps", r.steps),
    }
}
