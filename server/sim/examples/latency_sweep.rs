//! The latency-compensation sweep of docs/plant.md#latency-compensation: E_a of the drag-aware
//! and the drag-unaware controller, with and without compensation matched to the latency, on
//! both presets (`circle`/`lemniscate` fly `realistic`, `paper_*` fly `paper`) and both paths.
//!
//! `cargo run --release -p quadzen-sim --example latency_sweep [-- MS ...]`: the latencies in
//! ms (default 10 20 35 50 70), each the mean total latency of the pipeline. On `realistic`
//! that is the command latency; on `paper` the estimate's delay and its mean age (half a
//! sample period) are part of it and the command latency is the rest, as the preset itself
//! makes its 32 ms. Prints a markdown table, E_a in cm, `crash` for a lost flight.

use rayon::prelude::*;

use quadzen_sim::control::DragCoefficients;
use quadzen_sim::scenario::{ControllerVariant, Scenario};

fn scenarios_dir() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

/// `name` with a mean total latency of `total` s and `compensation` s compensated.
fn scenario(name: &str, total: f64, compensation: f64, variant: ControllerVariant) -> Result<Scenario, String> {
    let path = scenarios_dir().join(format!("{name}.toml"));
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let base = Scenario::from_toml(&text, name).map_err(|e| e.to_string())?;
    let estimate = base.plant().estimate;
    let age = if estimate.rate_hz > 0.0 { 0.5 / estimate.rate_hz } else { 0.0 };
    let command = total - estimate.delay - age;
    if command < -1e-9 {
        return Err(format!("{name}: a total latency of {total} s is below the estimate's own {} s", total - command));
    }
    let mut file = base.file().clone();
    file.plant.latency = Some(command.max(0.0));
    file.controller.latency_compensation = compensation;
    let mut s = Scenario::from_file(file, name).map_err(|e| e.to_string())?;
    s.set_controller(variant, Some(DragCoefficients::CIRCLE_ID));
    Ok(s)
}

/// E_a, m, or `None` for a crash.
fn e_a(name: &str, total: f64, compensation: f64, variant: ControllerVariant) -> Result<Option<f64>, String> {
    let r = quadzen_sim::fly(&scenario(name, total, compensation, variant)?, |_, _| {});
    Ok(r.crash.is_none().then_some(r.tracking.rmse))
}

fn cm(e: Option<f64>) -> String {
    e.map_or_else(|| "crash".into(), |e| format!("{:.2}", 100.0 * e))
}

/// (preset, path, scenario file) of the sweep.
const FLIGHTS: [(&str, &str, &str); 4] = [
    ("realistic", "circle", "circle"),
    ("realistic", "lemniscate", "lemniscate"),
    ("paper", "circle", "paper_circle"),
    ("paper", "lemniscate", "paper_lemniscate"),
];

/// The controllers of the sweep.
const CONTROLLERS: [(&str, ControllerVariant); 2] =
    [("drag-aware", ControllerVariant::DragAware), ("drag-unaware", ControllerVariant::NoDrag)];

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let ms: Vec<f64> = if args.is_empty() {
        vec![10.0, 20.0, 35.0, 50.0, 70.0]
    } else {
        args.iter()
            .map(|a| a.parse::<f64>().map_err(|e| format!("latency `{a}` (ms): {e}")))
            .collect::<Result<_, _>>()?
    };
    let rows: Vec<(&str, &str, &str, &str, ControllerVariant)> = FLIGHTS
        .iter()
        .flat_map(|&(preset, path, file)| CONTROLLERS.map(|(label, v)| (preset, path, file, label, v)))
        .collect();
    // Every (row, latency) pair: E_a without and with compensation.
    let jobs: Vec<(usize, usize)> = (0..rows.len()).flat_map(|r| (0..ms.len()).map(move |k| (r, k))).collect();
    let cells = jobs
        .par_iter()
        .map(|&(r, k)| {
            let (_, _, file, _, v) = rows[r];
            let total = 1e-3 * ms[k];
            Ok((e_a(file, total, 0.0, v)?, e_a(file, total, total, v)?))
        })
        .collect::<Result<Vec<_>, String>>()?;
    let header: Vec<String> = ms.iter().map(|m| format!("{m} ms")).collect();
    println!("E_a in cm, uncompensated → compensated (compensation = latency)\n");
    println!("| preset | path | controller | {} |", header.join(" | "));
    println!("|---|---|---|{}", "---|".repeat(ms.len()));
    for (r, &(preset, path, _, label, _)) in rows.iter().enumerate() {
        let mut line = format!("| {preset} | {path} | {label} |");
        for k in 0..ms.len() {
            let (without, with) = cells[r * ms.len() + k];
            let worse = match (without, with) {
                (_, None) => true,
                (Some(a), Some(b)) => b > a,
                (None, Some(_)) => false,
            };
            let mark = if worse { " (worse)" } else { "" };
            line += &format!(" {} → {}{mark} |", cm(without), cm(with));
        }
        println!("{line}");
    }
    Ok(())
}
