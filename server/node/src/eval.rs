//! `quadzen eval`: the layout of the paper's Table I, and error by speed on ramps.

use anyhow::Result;
use quadzen_sim::scenario::ControllerVariant;
use quadzen_sim::{FlightReport, SpeedBins, control::DragCoefficients, scenario::Scenario};

use crate::cli::EvalArgs;
use crate::fly::{e_a_cell, measured};
use crate::scenarios;
use crate::speed_table;
use crate::viz;

/// The three conditions of Table I.
pub const CONDITIONS: [(&str, Option<DragCoefficients>); 3] = [
    ("no-drag", None),
    ("circle-id", Some(DragCoefficients::CIRCLE_ID)),
    ("lemniscate-id", Some(DragCoefficients::LEMNISCATE_ID)),
];

struct Row {
    trajectory: String,
    condition: &'static str,
    report: FlightReport,
    bins: SpeedBins,
}

pub fn exec(args: &EvalArgs) -> Result<()> {
    let names = if args.scenario.is_empty() {
        vec!["circle".to_string(), "lemniscate".to_string()]
    } else {
        args.scenario.clone()
    };
    let scenarios: Vec<Scenario> = names.iter().map(|n| scenarios::load(n)).collect::<Result<_>>()?;

    let recording = match &args.viewer.rerun {
        Some(sink) => viz::open(sink, "quadzen eval", None)?,
        None => None,
    };
    if let Some(rec) = &recording {
        let names: Vec<String> = scenarios.iter().map(|s| s.name().to_string()).collect();
        for s in &scenarios {
            viz::log_scene(rec, s.name(), s.reference(), s.warmup() + s.duration())?;
        }
        viz::send_blueprint(rec, &names)?;
    }
    let jobs: Vec<(&Scenario, &'static str, Option<DragCoefficients>)> =
        scenarios.iter().flat_map(|s| CONDITIONS.iter().map(move |(c, d)| (s, *c, *d))).collect();
    // Independent flights: one thread each.
    let rows: Vec<Row> = std::thread::scope(|scope| {
        let handles: Vec<_> = jobs
            .iter()
            .enumerate()
            .map(|(k, (s, condition, drag))| {
                let recording = recording.clone();
                scope.spawn(move || -> Result<Row> {
                    let mut s = (*s).clone();
                    match drag {
                        None => s.set_controller(ControllerVariant::NoDrag, None),
                        Some(d) => s.set_controller(ControllerVariant::DragAware, Some(*d)),
                    }
                    let mut bins = SpeedBins::default();
                    // The first condition of each trajectory draws the moving reference point.
                    let mut logger = match &recording {
                        Some(rec) => Some(
                            viz::FlightLogger::new(
                                rec,
                                s.name(),
                                condition,
                                viz::color_for(condition, k),
                                &s.plant().vehicle,
                                k % CONDITIONS.len() == 0,
                            )?
                            .with_every(args.viewer.rerun_every),
                        ),
                        None => None,
                    };
                    let report = quadzen_sim::fly(&s, |rec, measured| {
                        if measured {
                            bins.push(rec.v_ref.norm(), rec.e_p);
                        }
                        if let Some(l) = logger.as_mut() {
                            l.record(rec, 0.0);
                        }
                    });
                    if let Some(l) = logger {
                        l.finish()?;
                    }
                    Ok(Row { trajectory: s.name().to_string(), condition, report, bins })
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|_| Err(anyhow::anyhow!("a flight thread panicked"))))
            .collect::<Result<Vec<Row>>>()
    })?;
    if let Some(rec) = &recording {
        rec.flush_blocking().map_err(|e| anyhow::anyhow!("rerun: flushing the recording: {e}"))?;
    }

    if args.json {
        let rows: Vec<_> = rows
            .iter()
            .map(|r| {
                serde_json::json!({
                    "trajectory": r.trajectory,
                    "condition": r.condition,
                    "max_cm": measured(&r.report, r.report.tracking.max),
                    "std_cm": measured(&r.report, r.report.tracking.std),
                    "rmse_cm": r.report.e_a().map(|e| 100.0 * e),
                    "samples": r.report.tracking.samples,
                    "crash": r.report.crash,
                })
            })
            .collect();
        let warnings: serde_json::Map<String, serde_json::Value> =
            scenarios.iter().map(|s| (s.name().to_string(), serde_json::json!(s.warnings()))).collect();
        println!("{}", serde_json::json!({ "rows": rows, "warnings": warnings }));
        return Ok(());
    }

    println!("Table I layout (simulated; the paper's real-flight values in docs/README): errors in cm");
    println!("{:<16} {:<14} {:>14} {:>14} {:>10}  crash", "trajectory", "condition", "max |E_p|", "std |E_p|", "E_a");
    for r in &rows {
        let t = &r.report.tracking;
        println!(
            "{:<16} {:<14} {:>14.2} {:>14.2} {:>10}  {}",
            r.trajectory,
            r.condition,
            100.0 * t.max,
            100.0 * t.std,
            e_a_cell(&r.report),
            r.report.crash.map_or("none".to_string(), |c| c.to_string())
        );
    }
    for s in &scenarios {
        crate::fly::print_warnings(s);
    }
    for s in &scenarios {
        if s.path().ramps() {
            println!("\n{}: RMS |E_p| by reference speed (P Fig. 6-7)", s.name());
            let cols: Vec<(&str, &SpeedBins)> =
                rows.iter().filter(|r| r.trajectory == s.name()).map(|r| (r.condition, &r.bins)).collect();
            if !cols.is_empty() {
                speed_table::print(&cols);
            }
        }
    }
    Ok(())
}
