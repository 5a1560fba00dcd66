//! `quadzen identify`: the command-line front of `quadzen-identify` (P §VI): a progress bar,
//! a summary, and the coefficients as a `[controller]` TOML fragment.

use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use quadzen_identify::{
    Coefficient, IdentifyConfig, IdentifyOutcome, IterationRecord, controller_toml, drag_list, identify,
    read_controller_toml,
};
use quadzen_sim::control::DragCoefficients;
use quadzen_sim::scenario::ControllerVariant;

use crate::scenarios;
use crate::search_args::SearchArgs;

#[derive(Debug, Args)]
pub struct IdentifyArgs {
    /// A periodic scenario (file or built-in name) to fly for every cost evaluation: its plant,
    /// gains, trajectory and seed.
    #[arg(long, short)]
    pub scenario: String,
    /// The coefficients to identify, comma-separated: any of dx, dy, dz, kh.
    #[arg(long, default_value = "dx,dy", value_parser = parse_params)]
    pub params: ParamList,
    /// Measured loops of the trajectory per flight (the paper: 2).
    #[arg(long, default_value_t = 2.0)]
    pub loops: f64,
    /// Unmeasured loops flown before them, so the start-up transient does not count.
    #[arg(long, default_value_t = 1.0)]
    pub warmup_loops: f64,
    /// Starting point: one value per parameter, or four (dx,dy,dz,kh) to also set the ones
    /// held fixed. Default all zero.
    #[arg(long, value_parser = parse_numbers, allow_hyphen_values = true)]
    pub start: Option<Numbers>,
    /// First simplex step: one per parameter, or one for all. Default 0.1 for d, 0.01 for kh.
    #[arg(long, value_parser = parse_numbers, allow_hyphen_values = true)]
    pub step: Option<Numbers>,
    /// Converged when every coefficient changes by less than this in one iteration (and every
    /// vertex lies within it of the best); 1/s for d, 1/m for kh. 0 runs to --max-iter.
    #[arg(long, default_value_t = 1e-3, allow_negative_numbers = true)]
    pub tol: f64,
    /// Stop after this many Nelder-Mead iterations in all (resumed ones included).
    #[arg(long, default_value_t = 200)]
    pub max_iter: u64,
    #[command(flatten)]
    pub search: SearchArgs,
}

/// `--params`, parsed.
#[derive(Debug, Clone)]
pub struct ParamList(pub Vec<Coefficient>);

/// A comma-separated list of numbers.
#[derive(Debug, Clone)]
pub struct Numbers(pub Vec<f64>);

fn parse_params(s: &str) -> Result<ParamList, String> {
    Coefficient::parse_list(s).map(ParamList).map_err(|e| e.to_string())
}

fn parse_numbers(s: &str) -> Result<Numbers, String> {
    s.split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|e| format!("`{}`: {e}", p.trim())))
        .collect::<Result<Vec<_>, _>>()
        .map(Numbers)
}

pub fn exec(args: &IdentifyArgs) -> Result<()> {
    let scenario = scenarios::load(&args.scenario)?;
    let mut config = IdentifyConfig::new(scenario).with_params(args.params.0.clone());
    if let Some(Numbers(v)) = &args.start {
        config.set_start(v)?;
    }
    if let Some(Numbers(v)) = &args.step {
        config.set_steps(v)?;
    }
    config.loops = args.loops;
    config.warmup_loops = args.warmup_loops;
    config.tol = args.tol;
    config.max_iter = args.max_iter;
    config.checkpoint.clone_from(&args.search.checkpoint);
    config.parallelism = args.search.jobs;
    config.validate()?;
    let params = names(&config.params);

    let bar = args.search.progress_bar(config.max_iter)?;
    let started = Instant::now();
    let outcome = identify(&config, |r| {
        // Message first: a redraw may come between the two calls.
        bar.set_message(progress_message(r, &config.params));
        bar.set_position(r.iteration);
    });
    bar.finish_and_clear();
    let outcome = outcome.with_context(|| format!("identifying {params} on scenario `{}`", config.scenario.name()))?;
    let elapsed = started.elapsed();

    if let Some(path) = &args.search.out {
        let text = controller_toml(&outcome, config.scenario.name(), &params);
        std::fs::write(path, &text).with_context(|| format!("writing {}", path.display()))?;
        check_fragment(path, &outcome.coefficients)?;
    }
    if args.search.json {
        let value = serde_json::json!({
            "scenario": config.scenario.name(),
            "params": params,
            "loops": config.loops,
            "warmup_loops": config.warmup_loops,
            "tol": config.tol,
            "seconds": elapsed.as_secs_f64(),
            "e_a_start_cm": 100.0 * outcome.start_cost,
            "e_a_cm": 100.0 * outcome.cost,
            "outcome": outcome,
        });
        println!("{value}");
    } else {
        print_summary(args, &config, &outcome, elapsed);
    }
    Ok(())
}

fn names(params: &[Coefficient]) -> String {
    params.iter().map(|c| c.name()).collect::<Vec<_>>().join(",")
}

fn progress_message(r: &IterationRecord, params: &[Coefficient]) -> String {
    let coefficients: Vec<String> = params.iter().map(|c| format!("{c} {:.4}", c.get(&r.best))).collect();
    format!("best E_a {:.3} cm  {}  ({} flights)", 100.0 * r.best_cost, coefficients.join("  "), r.flights)
}

/// Reads the fragment back as a scenario's `[controller]` table and checks it says what was
/// identified.
fn check_fragment(path: &std::path::Path, drag: &DragCoefficients) -> Result<()> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading back {}", path.display()))?;
    let spec = read_controller_toml(&text).with_context(|| format!("{} does not parse back", path.display()))?;
    if spec.variant != ControllerVariant::DragAware || spec.drag != *drag {
        bail!("{} reads back as {:?} {:?}, not the identified {drag:?}", path.display(), spec.variant, spec.drag);
    }
    Ok(())
}

fn print_summary(args: &IdentifyArgs, config: &IdentifyConfig, o: &IdentifyOutcome, elapsed: Duration) {
    let d = o.coefficients;
    println!(
        "identify   {} on `{}`: {} measured loop(s) per flight after {} warm-up loop(s)",
        names(&config.params),
        config.scenario.name(),
        config.loops,
        config.warmup_loops
    );
    let resumed = o.resumed_from.map_or(String::new(), |k| format!(", resumed from iteration {k}"));
    println!(
        "stopped    {} after {} iterations (tol {}){resumed}; {} flights in all, {:.2} s this run",
        o.stop,
        o.iterations,
        config.tol,
        o.flights,
        elapsed.as_secs_f64()
    );
    println!("E_a before {:8.3} cm   (start {})", 100.0 * o.start_cost, drag_list(&o.start));
    println!("E_a after  {:8.3} cm", 100.0 * o.cost);
    println!("identified dx {}  dy {}  dz {}  kh {}", d.dx, d.dy, d.dz, d.kh);
    // `--drag=`: a negative first coefficient would otherwise read as an option.
    match d.check("the identified coefficients") {
        Ok(()) => println!("fly with   quadzen fly --scenario {} --drag={}", args.scenario, drag_list(&d)),
        Err(e) => println!("not flyable as identified: {e}"),
    }
    if let Some(path) = &args.search.out {
        println!("wrote      {} (a [controller] table for a scenario file)", path.display());
    }
}
