//! `quadzen fly`: one flight, its Table I statistics, optionally a CSV log.

use std::fs::File;
use std::io::{BufWriter, Write};

use anyhow::{Context, Result};
use quadzen_sim::scenario::ControllerVariant;
use quadzen_sim::trajectory::PathSpec;
use quadzen_sim::{FlightReport, Scenario, StepRecord};

use crate::cli::FlyArgs;
use crate::csv_log;
use crate::scenarios;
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
            bins.push(rec);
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
            "max_cm": 100.0 * report.tracking.max,
            "std_cm": 100.0 * report.tracking.std,
            "rmse_cm": 100.0 * report.tracking.rmse,
            "samples": report.tracking.samples,
            "crash": report.crash,
        });
        println!("{value}");
    } else {
        print_report(&scenario, &report);
        if is_ramp(scenario.path()) {
            println!("\nE_a by reference speed (P Fig. 6-7):");
            bins.print(&[("cm", &bins)]);
        }
    }
    Ok(())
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

fn print_report(s: &Scenario, r: &FlightReport) {
    println!("scenario   {}  ({})", s.name(), s.description());
    println!("controller {}", controller_label(s));
    println!(
        "max |E_p| {:7.2} cm   std |E_p| {:6.2} cm   E_a {:7.2} cm   over {} control cycles",
        100.0 * r.tracking.max,
        100.0 * r.tracking.std,
        100.0 * r.tracking.rmse,
        r.tracking.samples
    );
    match r.crash {
        None => println!("crash      none"),
        Some(c) => println!("crash      {c} after {} control steps", r.steps),
    }
}

/// Whether the path ramps its speed (P Fig. 6-7).
pub fn is_ramp(path: &PathSpec) -> bool {
    match path {
        PathSpec::Circle(c) => c.ramp.is_some(),
        PathSpec::Lemniscate(l) => l.ramp.is_some(),
        _ => false,
    }
}

/// RMS |E_p| per 0.5 m/s bin of reference speed.
#[derive(Debug, Default, Clone)]
pub struct SpeedBins {
    sum_sq: Vec<f64>,
    n: Vec<u64>,
}

pub const BIN_WIDTH: f64 = 0.5;

impl SpeedBins {
    pub fn push(&mut self, r: &StepRecord) {
        let i = (r.v_ref.norm() / BIN_WIDTH).floor() as usize;
        if self.n.len() <= i {
            self.n.resize(i + 1, 0);
            self.sum_sq.resize(i + 1, 0.0);
        }
        self.n[i] += 1;
        self.sum_sq[i] += r.e_p * r.e_p;
    }

    pub fn len(&self) -> usize {
        self.n.len()
    }

    /// RMS |E_p| in bin `i`, m, or None when empty.
    pub fn rms(&self, i: usize) -> Option<f64> {
        (self.n.get(i).copied().unwrap_or(0) > 0).then(|| (self.sum_sq[i] / self.n[i] as f64).sqrt())
    }

    /// Prints columns side by side, one per labelled set of bins.
    pub fn print(&self, columns: &[(&str, &SpeedBins)]) {
        let rows = columns.iter().map(|(_, b)| b.len()).max().unwrap_or(0);
        print!("  speed m/s ");
        for (label, _) in columns {
            print!(" {label:>14}");
        }
        println!();
        for i in 0..rows {
            print!("  {:4.1}-{:4.1} ", i as f64 * BIN_WIDTH, (i + 1) as f64 * BIN_WIDTH);
            for (_, b) in columns {
                match b.rms(i) {
                    Some(x) => print!(" {:11.2} cm", 100.0 * x),
                    None => print!(" {:>14}", "-"),
                }
            }
            println!();
        }
    }
}
