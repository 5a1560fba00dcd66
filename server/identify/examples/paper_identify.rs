//! The paper's identification (P §VII-C) on the paper preset (docs/plant.md#the-paper-preset,
//! docs/identification.md#the-paper-preset): (d_x, d_y) identified from zero on
//! `paper_circle`, `paper_lemniscate` and `paper_circle_2p8` (the circle at 2.8 m/s) with d_z = 0 and k_h = 0.009 held, as the paper did,
//! against the paper's identified values; then with d_z free too, to show whether d_z takes
//! up the error floor; and each set's E_a over the scenario's ten loops.
//!
//! `cargo run --release -p quadzen-identify --example paper_identify [KEY=VALUE ...]`, with
//! `[plant]` keys overridden as in `paper_fit` (written into the files' `[plant]` table).

use std::path::PathBuf;

use quadzen_identify::{Coefficient, IdentifyConfig, identify};
use quadzen_sim::control::DragCoefficients;
use quadzen_sim::scenario::{ControllerVariant, Scenario};

/// P §VII-C: (d_x, d_y) identified on the circle and on the lemniscate, 1/s.
const PAPER: [(&str, [f64; 2]); 3] =
    [("paper_circle", [0.544, 0.386]), ("paper_lemniscate", [0.491, 0.236]), ("paper_circle_2p8", [0.425, 0.256])];

fn load(name: &str, overrides: &[String]) -> Result<Scenario, Box<dyn std::error::Error>> {
    let dir = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into());
    let path = PathBuf::from(dir).join(format!("../../scenarios/{name}.toml"));
    let text = std::fs::read_to_string(&path)?;
    let extra: String = overrides.iter().map(|o| format!("\n{}", o.replacen('=', " = ", 1))).collect();
    let text = text.replacen("preset = \"paper\"", &format!("preset = \"paper\"{extra}"), 1);
    Ok(Scenario::from_toml(&text, &path.display().to_string())?)
}

/// E_a over the scenario's own length (ten loops after a warm-up loop) with `drag`, m.
fn ten_loops(s: &Scenario, drag: DragCoefficients) -> f64 {
    let mut s = s.clone();
    s.set_controller(ControllerVariant::DragAware, Some(drag));
    let r = quadzen_sim::fly(&s, |_, _| {});
    r.e_a().unwrap_or(f64::INFINITY)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let overrides: Vec<String> = std::env::args().skip(1).collect();
    for (name, paper) in PAPER {
        let s = load(name, &overrides)?;
        for params in [vec![Coefficient::Dx, Coefficient::Dy], vec![Coefficient::Dx, Coefficient::Dy, Coefficient::Dz]]
        {
            let mut config = IdentifyConfig::new(s.clone()).with_params(params.clone());
            config.set_start(&[0.0, 0.0, 0.0, 0.009])?;
            let out = identify(&config, |_| {})?;
            let d = out.coefficients;
            println!(
                "{name:<17} {:<9} d_x {:.3} d_y {:.3} d_z {:+.3} (paper {:.3} {:.3}: {:+.1} % {:+.1} %)  E_a 2 loops {:.2} -> {:.2} cm, 10 loops {:.2} cm, {} iterations",
                params.iter().map(|c| c.name()).collect::<Vec<_>>().join(","),
                d.dx,
                d.dy,
                d.dz,
                paper[0],
                paper[1],
                100.0 * (d.dx / paper[0] - 1.0),
                100.0 * (d.dy / paper[1] - 1.0),
                100.0 * out.start_cost,
                100.0 * out.cost,
                100.0 * ten_loops(&s, d),
                out.iterations,
            );
        }
    }
    Ok(())
}
