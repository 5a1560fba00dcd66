//! The calibration of the paper preset (docs/plant.md#the-paper-preset): flies the circle rows
//! of P Table I on `scenarios/paper_circle.toml` over a grid of its one fitted parameter, the
//! thrust error, and prints the cost of each point and the best.
//!
//! `cargo run --release -p quadzen-sim --example paper_fit -- fit`: the fit.
//! `cargo run --release -p quadzen-sim --example paper_fit -- latency`: the circle rows over
//! a sweep of the command latency (not fitted; they hardly depend on it).
//! `cargo run --release -p quadzen-sim --example paper_fit -- cells [KEY=VALUE ...]`: the six
//! cells and the ramp windows of the paper preset, with `[plant]` keys overridden, e.g.
//! `latency=0.03 thrust_error=0.0` (written into the files' `[plant]` table).
//!
//! The cost is the sum over the three circle cells of (ln(E_a / E_a,paper))^2: relative errors,
//! so that the 17.53 cm cell does not outweigh the 6.54 cm one.

use std::path::PathBuf;

use quadzen_sim::control::DragCoefficients;
use quadzen_sim::scenario::{ControllerVariant, Scenario};

/// P Table I, E_a in m: (no drag, circle-identified, lemniscate-identified).
const CIRCLE: [f64; 3] = [0.1753, 0.0654, 0.0816];
const LEMNISCATE: [f64; 3] = [0.1127, 0.0556, 0.0551];

fn scenarios_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

fn load(name: &str, overrides: &[String]) -> Result<Scenario, Box<dyn std::error::Error>> {
    let path = scenarios_dir().join(format!("{name}.toml"));
    let mut text = std::fs::read_to_string(&path)?;
    let extra: String = overrides.iter().map(|o| format!("\n{}", o.replacen('=', " = ", 1))).collect();
    text = text.replacen("preset = \"paper\"", &format!("preset = \"paper\"{extra}"), 1);
    Ok(Scenario::from_toml(&text, &path.display().to_string())?)
}

const CONDITIONS: [(ControllerVariant, DragCoefficients); 3] = [
    (ControllerVariant::NoDrag, DragCoefficients::NONE),
    (ControllerVariant::DragAware, DragCoefficients::CIRCLE_ID),
    (ControllerVariant::DragAware, DragCoefficients::LEMNISCATE_ID),
];

/// E_a (m) of the three conditions on `name`; infinite for a crash.
fn cells(name: &str, overrides: &[String]) -> Result<[f64; 3], Box<dyn std::error::Error>> {
    let base = load(name, overrides)?;
    let mut out = [0.0; 3];
    for (cell, (variant, drag)) in out.iter_mut().zip(CONDITIONS) {
        let mut s = base.clone();
        s.set_controller(variant, Some(drag));
        let r = quadzen_sim::fly(&s, |_, _| {});
        *cell = if r.crash.is_some() { f64::INFINITY } else { r.tracking.rmse };
    }
    Ok(out)
}

fn cost(e: &[f64; 3], paper: &[f64; 3]) -> f64 {
    e.iter().zip(paper).map(|(e, p)| (e / p).ln().powi(2)).sum()
}

fn cm(e: &[f64]) -> String {
    e.iter().map(|x| format!("{:6.2}", 100.0 * x)).collect::<Vec<_>>().join(" ")
}

/// RMS |E_p| per 0.5 m/s of the ramp's maximum speed (3 s windows of the 30 s ramp), m.
fn ramp(name: &str, overrides: &[String], k: usize) -> Result<Vec<f64>, Box<dyn std::error::Error>> {
    let mut s = load(name, overrides)?;
    let (variant, drag) = CONDITIONS[k];
    s.set_controller(variant, Some(drag));
    let (mut sum, mut n) = (vec![0.0; 10], vec![0usize; 10]);
    quadzen_sim::fly(&s, |rec, measured| {
        let i = ((rec.t / 3.0) as usize).min(9);
        if measured {
            sum[i] += rec.e_p * rec.e_p;
            n[i] += 1;
        }
    });
    Ok(sum.iter().zip(&n).map(|(s, &k)| (s / k.max(1) as f64).sqrt()).collect())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("fit") => {
            // The one fitted parameter: the thrust error, on a grid of 0.25 % over +-6 %.
            let mut best = (f64::INFINITY, 0.0);
            for ei in -24..=24 {
                let error = 0.0025 * ei as f64;
                let e = cells("paper_circle", &[format!("thrust_error={error}")])?;
                let c = cost(&e, &CIRCLE);
                println!("thrust_error {error:+.4}: circle {} cost {c:.4}", cm(&e));
                if c < best.0 {
                    best = (c, error);
                }
            }
            println!("best: thrust_error {:+.4} cost {:.4}", best.1, best.0);
        }
        Some("latency") => {
            // Not fitted: how little the circle rows say about the true latency.
            for li in 0..=8 {
                let latency = 0.005 * li as f64;
                let e = cells("paper_circle", &[format!("latency={latency}")])?;
                println!("latency {latency:.3}: circle {} cost {:.4}", cm(&e), cost(&e, &CIRCLE));
            }
        }
        Some("cells") => {
            let o = &args[1..];
            let c = cells("paper_circle", o)?;
            let l = cells("paper_lemniscate", o)?;
            println!("circle     {}   paper {}   ratio {}", cm(&c), cm(&CIRCLE), ratios(&c, &CIRCLE));
            println!("lemniscate {}   paper {}   ratio {}", cm(&l), cm(&LEMNISCATE), ratios(&l, &LEMNISCATE));
            for name in ["paper_circle_ramp", "paper_lemniscate_ramp"] {
                for k in 0..3 {
                    println!("{name} cond {k}: {}", cm(&ramp(name, o, k)?));
                }
            }
        }
        _ => return Err("usage: paper_fit fit | latency | cells [KEY=VALUE ...]".into()),
    }
    Ok(())
}

fn ratios(e: &[f64; 3], paper: &[f64; 3]) -> String {
    e.iter().zip(paper).map(|(e, p)| format!("{:5.2}", e / p)).collect::<Vec<_>>().join(" ")
}
