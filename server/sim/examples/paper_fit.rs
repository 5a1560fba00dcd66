//! The calibration of the paper preset (docs/plant.md#the-paper-preset): flies the six cells
//! of P Table I on `scenarios/paper_circle.toml` and `paper_lemniscate.toml` and compares max,
//! std and E_a of |E_p| with the paper's.
//!
//! `cargo run --release -p quadzen-sim --example paper_fit -- cells [KEY=VALUE ...]`: the six
//! cells (max, std, E_a, and the ratio of each to the paper's), the vertical and horizontal
//! parts of the error, and the ramps' RMS |E_p| per 0.5 m/s of reference speed (P Figs. 6–7),
//! with `[plant]` keys overridden, e.g. `latency=0.03 thrust_error=0.0` (written into the
//! files' `[plant]` table).
//! `cargo run --release -p quadzen-sim --example paper_fit -- fit [KEY=VALUE ...]`: the fit,
//! a coordinate search over the fitted parameters on the circle row alone (its nine numbers).
//!
//! The cost is the sum over the circle's three cells and their three statistics of
//! l^2 + 20 max(0, l - ln 1.2)^2, l = |ln(sim / paper)|: relative errors, so that the 17.53 cm
//! cell does not outweigh the 2.11 cm one, with a steep wall beyond 20 % so that no number is
//! traded out of the window for the others.

use std::path::PathBuf;

use quadzen_sim::SpeedBins;
use quadzen_sim::control::DragCoefficients;
use quadzen_sim::scenario::{ControllerVariant, Scenario};
use rayon::prelude::*;

/// P Table I, in m: per condition (no drag, circle-identified, lemniscate-identified),
/// (max |E_p|, std |E_p|, E_a).
const CIRCLE: [[f64; 3]; 3] = [[0.2108, 0.0211, 0.1753], [0.1454, 0.0263, 0.0654], [0.1239, 0.0253, 0.0816]];
const LEMNISCATE: [[f64; 3]; 3] = [[0.1679, 0.0319, 0.1127], [0.1025, 0.0230, 0.0556], [0.1002, 0.0223, 0.0551]];

const CONDITIONS: [(ControllerVariant, DragCoefficients); 3] = [
    (ControllerVariant::NoDrag, DragCoefficients::NONE),
    (ControllerVariant::DragAware, DragCoefficients::CIRCLE_ID),
    (ControllerVariant::DragAware, DragCoefficients::LEMNISCATE_ID),
];

/// The fitted parameters: name, first value, step of the coordinate search, bounds. A name
/// is a `[plant]` key, or one of `override_line`'s shorthands.
const FITTED: [(&str, f64, f64, f64, f64); 6] = [
    ("thrust_error", 0.01, 0.005, -0.015, 0.015),
    ("thrust_error_rate", -0.001, 0.0002, -0.001, 0.001),
    ("thrust_error_std", 0.04, 0.005, 0.0, 0.05),
    ("thrust_error_time_constant", 1.5, 0.5, 0.1, 10.0),
    ("spread", 0.0, 0.005, 0.0, 0.05),
    ("gust", 0.1, 0.05, 0.0, 1.0),
];

/// The `[plant]` line of a fitted parameter: `spread` s is `rotor_thrust_spread` (s, s, -s, -s)
/// (the left rotors stronger than the right ones), `gust` g is horizontal gusts of g m/s with
/// a correlation time of 1 s; anything else is the key itself.
fn override_line(key: &str, value: f64) -> String {
    match key {
        "spread" => format!("rotor_thrust_spread=[{value},{value},{},{}]", -value, -value),
        "gust" => format!("wind={{gust_std=[{value},{value},0.0],gust_time_constant=GUST_TIME}}"),
        "gust_time" => format!("gust_time={value}"),
        _ => format!("{key}={value}"),
    }
}

fn scenarios_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

fn load(name: &str, overrides: &[String]) -> Result<Scenario, Box<dyn std::error::Error>> {
    let path = scenarios_dir().join(format!("{name}.toml"));
    let text = std::fs::read_to_string(&path)?;
    let extra: String = overrides.iter().map(|o| format!("\n{}", o.replacen('=', " = ", 1))).collect();
    let text = text.replacen("preset = \"paper\"", &format!("preset = \"paper\"{extra}"), 1);
    // `gust_time` is no line of its own but the time constant of `gust`'s.
    let gust_time = overrides.iter().find_map(|o| o.strip_prefix("gust_time=")).unwrap_or("1.0");
    let text: String = text
        .lines()
        .filter(|l| !l.starts_with("gust_time"))
        .collect::<Vec<_>>()
        .join("\n")
        .replace("GUST_TIME", gust_time);
    Ok(Scenario::from_toml(&text, &path.display().to_string())?)
}

/// One cell's statistics, m: max, std and RMS of |E_p|, and the RMS of its vertical and
/// horizontal parts; all infinite for a crash.
#[derive(Debug, Clone, Copy)]
struct Cell {
    stats: [f64; 3],
    rms_z: f64,
    rms_xy: f64,
}

fn fly_cell(s: &Scenario) -> Cell {
    let (mut zz, mut xy, mut n) = (0.0, 0.0, 0usize);
    let r = quadzen_sim::fly(s, |rec, measured| {
        if measured {
            let e = rec.p - rec.p_ref;
            zz += e.z * e.z;
            xy += e.x * e.x + e.y * e.y;
            n += 1;
        }
    });
    if r.crash.is_some() {
        return Cell { stats: [f64::INFINITY; 3], rms_z: f64::INFINITY, rms_xy: f64::INFINITY };
    }
    let t = r.tracking;
    let n = n.max(1) as f64;
    Cell { stats: [t.max, t.std, t.rmse], rms_z: (zz / n).sqrt(), rms_xy: (xy / n).sqrt() }
}

/// The three conditions on `name`.
fn row(name: &str, overrides: &[String]) -> Result<[Cell; 3], Box<dyn std::error::Error>> {
    let base = load(name, overrides)?;
    let cells: Vec<Cell> = CONDITIONS
        .par_iter()
        .map(|(variant, drag)| {
            let mut s = base.clone();
            s.set_controller(*variant, Some(*drag));
            fly_cell(&s)
        })
        .collect();
    Ok([cells[0], cells[1], cells[2]])
}

/// Relative excess beyond which `cost` adds a steep penalty: a margin inside the issue's
/// +-30 % window, so that the fit does not trade one number out of the window for others.
const WINDOW: f64 = 0.2;

fn cost(row: &[Cell; 3], paper: &[[f64; 3]; 3]) -> f64 {
    let edge = (1.0 + WINDOW).ln();
    row.iter()
        .zip(paper)
        .flat_map(|(c, p)| c.stats.iter().zip(p).map(|(e, p)| (e / p).ln().abs()))
        .map(|l| l * l + 20.0 * (l - edge).max(0.0).powi(2))
        .sum()
}

fn print_row(name: &str, row: &[Cell; 3], paper: &[[f64; 3]; 3]) {
    let labels = ["no-drag", "circle-id", "lemniscate-id"];
    for ((c, p), label) in row.iter().zip(paper).zip(labels) {
        let r: Vec<String> = c.stats.iter().zip(p).map(|(e, p)| format!("{:5.2}", e / p)).collect();
        println!(
            "{name:<11} {label:<14} max {:6.2} std {:5.2} E_a {:6.2} cm   paper {:6.2} {:5.2} {:6.2}   ratio {}   rms z {:5.2} xy {:5.2}",
            100.0 * c.stats[0],
            100.0 * c.stats[1],
            100.0 * c.stats[2],
            100.0 * p[0],
            100.0 * p[1],
            100.0 * p[2],
            r.join(" "),
            100.0 * c.rms_z,
            100.0 * c.rms_xy,
        );
    }
}

/// RMS |E_p| per 0.5 m/s of reference speed, as `quadzen eval` bins it, m.
fn ramp(name: &str, overrides: &[String], k: usize) -> Result<Vec<f64>, Box<dyn std::error::Error>> {
    let mut s = load(name, overrides)?;
    let (variant, drag) = CONDITIONS[k];
    s.set_controller(variant, Some(drag));
    let mut bins = SpeedBins::default();
    quadzen_sim::fly(&s, |rec, measured| {
        if measured {
            bins.push(rec.v_ref.norm(), rec.e_p);
        }
    });
    Ok((0..bins.len()).map(|i| bins.rms(i).unwrap_or(f64::NAN)).collect())
}

fn with(overrides: &[String], key: &str, value: f64) -> Vec<String> {
    let line = override_line(key, value);
    let prefix = format!("{}=", line.split('=').next().unwrap_or(key));
    let mut o: Vec<String> = overrides.iter().filter(|o| !o.starts_with(&prefix)).cloned().collect();
    o.push(line);
    o
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("fit") => {
            // Coordinate search: each parameter in turn moves by its step while that lowers
            // the cost, the steps halve when no move helps, three rounds of halving.
            let mut o: Vec<String> = args[1..].to_vec();
            let mut x: Vec<f64> = FITTED.iter().map(|f| f.1).collect();
            let mut steps: Vec<f64> = FITTED.iter().map(|f| f.2).collect();
            for (f, v) in FITTED.iter().zip(&x) {
                o = with(&o, f.0, *v);
            }
            let mut best = cost(&row("paper_circle", &o)?, &CIRCLE);
            println!("start {o:?} cost {best:.4}");
            for _ in 0..4 {
                let mut moved = true;
                while moved {
                    moved = false;
                    for (i, f) in FITTED.iter().enumerate() {
                        for dir in [1.0, -1.0] {
                            loop {
                                let trial = (x[i] + dir * steps[i]).clamp(f.3, f.4);
                                if trial == x[i] {
                                    break;
                                }
                                let ot = with(&o, f.0, trial);
                                let c = cost(&row("paper_circle", &ot)?, &CIRCLE);
                                println!("  {}={trial:.5}: cost {c:.4}", f.0);
                                if c < best {
                                    (best, x[i], o, moved) = (c, trial, ot, true);
                                } else {
                                    break;
                                }
                            }
                        }
                    }
                }
                steps.iter_mut().for_each(|s| *s *= 0.5);
                println!("round: {o:?} cost {best:.4}");
            }
            println!("best: {o:?} cost {best:.4}");
            print_row("circle", &row("paper_circle", &o)?, &CIRCLE);
        }
        Some("cells") => {
            let o: Vec<String> = args[1..].iter().filter(|a| !a.starts_with("--")).cloned().collect();
            let o = &o;
            let c = row("paper_circle", o)?;
            let l = row("paper_lemniscate", o)?;
            print_row("circle", &c, &CIRCLE);
            print_row("lemniscate", &l, &LEMNISCATE);
            println!("cost circle {:.4} lemniscate {:.4}", cost(&c, &CIRCLE), cost(&l, &LEMNISCATE));
            if !args.iter().any(|x| x == "--no-ramps") {
                for name in ["paper_circle_ramp", "paper_lemniscate_ramp"] {
                    for k in 0..2 {
                        let bins = ramp(name, o, k)?;
                        let cm: Vec<String> = bins.iter().map(|x| format!("{:5.2}", 100.0 * x)).collect();
                        println!("{name} {}: {}", ["no-drag", "circle-id"][k], cm.join(" "));
                    }
                }
            }
        }
        _ => return Err("usage: paper_fit fit [KEY=VALUE ...] | cells [KEY=VALUE ...] [--no-ramps]".into()),
    }
    Ok(())
}
