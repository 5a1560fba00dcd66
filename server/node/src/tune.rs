//! `quadzen tune`: the command-line front of `quadzen_identify::tune` (docs/tuning.md): a
//! progress bar, a summary, and the gains as a `[controller]` TOML fragment.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use quadzen_identify::{
    Evaluation, FIRST_HELD_OUT_SEED, Gain, IdentifyError, IterationRecord, TuneConfig, TuneOutcome, gains_toml,
    held_out_scenario, read_controller_toml, tune,
};
use quadzen_sim::control::Gains;
use quadzen_sim::scenario::Scenario;

use crate::scenarios;
use crate::search_args::SearchArgs;

#[derive(Debug, Args)]
pub struct TuneArgs {
    /// A training scenario (file or built-in name); repeat to tune over several at once. The
    /// held-out test scenarios (circle_gusts, lemniscate_gusts, paper_*) are refused.
    #[arg(long, short, required = true)]
    pub scenario: Vec<String>,
    /// Training seeds, e.g. `0-15` or `0-7,20`: each scenario is flown once per seed, as the
    /// env's `reset(seed=...)` episode. Seeds from 1000 on are held out and refused.
    #[arg(long, value_parser = parse_seeds)]
    pub seeds: Seeds,
    /// The gains to tune, comma-separated (default kp_xy,kd_xy,kp_z,kd_z,k_rp,ki_xy,ki_z).
    #[arg(long, value_parser = parse_gains)]
    pub params: Option<GainList>,
    /// Start from the gains of this `[controller]` fragment (e.g. a previous --out); default
    /// the first scenario's gains.
    #[arg(long)]
    pub start: Option<PathBuf>,
    /// Weight of the RMS body-rate command |w_des| in the cost, m per rad/s (0: tracking only).
    #[arg(long, default_value_t = 0.0)]
    pub effort_weight: f64,
    /// Replace each scenario's measured time, s (shorter episodes, a faster, noisier cost).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Converged when no gain moves by more than this fraction of its first step in an
    /// iteration (0 runs to --max-iter).
    #[arg(long, default_value_t = 0.01)]
    pub tol: f64,
    /// Stop after this many Nelder-Mead iterations in all (resumed ones included).
    #[arg(long, default_value_t = 100)]
    pub max_iter: u64,
    #[command(flatten)]
    pub search: SearchArgs,
}

/// `--seeds`, parsed.
#[derive(Debug, Clone)]
pub struct Seeds(pub Vec<u64>);

/// `--params`, parsed.
#[derive(Debug, Clone)]
pub struct GainList(pub Vec<Gain>);

fn parse_gains(s: &str) -> Result<GainList, String> {
    Gain::parse_list(s).map(GainList).map_err(|e| e.to_string())
}

/// `A-B` (inclusive), `A`, or a comma-separated list of those.
pub fn parse_seeds(s: &str) -> Result<Seeds, String> {
    let mut seeds = Vec::new();
    for part in s.split(',').map(str::trim) {
        let num = |t: &str| t.trim().parse::<u64>().map_err(|e| format!("seed `{}` in `{s}`: {e}", t.trim()));
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (num(a)?, num(b)?);
                if b < a {
                    return Err(format!("seed range `{part}` ends before it starts; write first-last, e.g. 0-15"));
                }
                seeds.extend(a..=b);
            }
            None => seeds.push(num(part)?),
        }
    }
    Ok(Seeds(seeds))
}

pub fn exec(args: &TuneArgs) -> Result<()> {
    let mut loaded = Vec::new();
    for s in &args.scenario {
        let scenario = scenarios::load(s)?;
        refuse_held_out_copy(s, &scenario)?;
        loaded.push(scenario);
    }
    let mut config = TuneConfig::new(loaded, args.seeds.0.clone());
    if let Some(GainList(p)) = &args.params {
        config = config.with_params(p.clone());
    }
    if let Some(path) = &args.start {
        config = config.with_start(start_gains(path)?);
    }
    config.effort_weight = args.effort_weight;
    config.duration = args.duration;
    config.tol = args.tol;
    config.max_iter = args.max_iter;
    config.checkpoint.clone_from(&args.search.checkpoint);
    config.parallelism = args.search.jobs;
    config.validate()?;

    let bar = args.search.progress_bar(config.max_iter)?;
    let started = Instant::now();
    let outcome = tune(&config, |r| {
        bar.set_message(progress_message(r, &config.params));
        bar.set_position(r.iteration);
    });
    bar.finish_and_clear();
    let names: Vec<&str> = config.scenarios.iter().map(Scenario::name).collect();
    let outcome = outcome.with_context(|| format!("tuning on {}", names.join(", ")))?;
    let seconds = started.elapsed().as_secs_f64();
    let how = format!(
        "quadzen tune {} --seeds {} --params {} --tol {} --max-iter {}{}{}; {:.0} s",
        args.scenario.iter().map(|s| format!("--scenario {s}")).collect::<Vec<_>>().join(" "),
        seeds_text(&config.seeds),
        config.params.iter().map(|g| g.name()).collect::<Vec<_>>().join(","),
        config.tol,
        config.max_iter,
        if args.effort_weight > 0.0 { format!(" --effort-weight {}", args.effort_weight) } else { String::new() },
        args.duration.map_or(String::new(), |d| format!(" --duration {d}")),
        seconds
    );
    if let Some(path) = &args.search.out {
        std::fs::write(path, gains_toml(&outcome, &how)).with_context(|| format!("writing {}", path.display()))?;
        check_fragment(path, &outcome.gains)?;
    }
    if args.search.json {
        let value =
            serde_json::json!({ "scenarios": names, "seeds": config.seeds, "seconds": seconds, "outcome": outcome });
        println!("{value}");
    } else {
        print_summary(args, &outcome, seconds);
    }
    Ok(())
}

/// A scenario file that flies exactly a held-out scenario under another name is held out too:
/// the comparison is of everything but the name, description, seed (the env reseeds every
/// episode) and controller (what tuning sets).
fn refuse_held_out_copy(given: &str, scenario: &Scenario) -> Result<()> {
    let flights = |s: &Scenario| -> Result<serde_json::Value> {
        let mut v = serde_json::to_value(s.file()).context("describing a scenario")?;
        if let Some(m) = v.as_object_mut() {
            for k in ["name", "description", "seed", "controller"] {
                m.remove(k);
            }
        }
        Ok(v)
    };
    let mine = flights(scenario)?;
    for (name, _) in scenarios::BUILTIN {
        if held_out_scenario(name).is_some() && held_out_scenario(scenario.name()).is_none() {
            let builtin = scenarios::load(name)?;
            if flights(&builtin)? == mine {
                return Err(IdentifyError::HeldOut {
                    what: format!("scenario `{given}` (it flies the held-out `{name}` under another name)"),
                }
                .into());
            }
        }
    }
    Ok(())
}

fn start_gains(path: &Path) -> Result<Gains> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading --start {}", path.display()))?;
    let spec = read_controller_toml(&text)
        .with_context(|| format!("--start {}: expected a `[controller]` table with `gains`", path.display()))?;
    Ok(spec.gains)
}

fn seeds_text(seeds: &[u64]) -> String {
    match (seeds.first(), seeds.last()) {
        (Some(a), Some(b)) if seeds.windows(2).all(|w| w[1] == w[0] + 1) => format!("{a}-{b}"),
        _ => seeds.iter().map(u64::to_string).collect::<Vec<_>>().join(","),
    }
}

fn progress_message(r: &IterationRecord<Gains>, params: &[Gain]) -> String {
    let gains: Vec<String> = params.iter().map(|g| format!("{g} {:.2}", g.get(&r.best))).collect();
    format!("best cost {:.3} cm  {}  ({} flights)", 100.0 * r.best_cost, gains.join("  "), r.flights)
}

/// Reads the fragment back as a scenario's `[controller]` table and checks it holds the gains.
fn check_fragment(path: &Path, gains: &Gains) -> Result<()> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading back {}", path.display()))?;
    let spec = read_controller_toml(&text).with_context(|| format!("{} does not parse back", path.display()))?;
    if spec.gains != *gains {
        bail!("{} reads back as {:?}, not the tuned {gains:?}", path.display(), spec.gains);
    }
    Ok(())
}

fn line(what: &str, e: &Evaluation) -> String {
    format!(
        "{what} cost {:7.3} cm   E_a {:7.3} cm   crashes {}/{}   RMS |w_des| {:.2} rad/s",
        100.0 * e.cost,
        100.0 * e.e_a,
        e.crashes,
        e.episodes,
        e.effort_rates
    )
}

fn print_summary(args: &TuneArgs, o: &TuneOutcome, seconds: f64) {
    let resumed = o.resumed_from.map_or(String::new(), |k| format!(", resumed from iteration {k}"));
    println!(
        "tune       {} over seeds {} (training; held out from {FIRST_HELD_OUT_SEED})",
        args.scenario.join(", "),
        seeds_text(&args.seeds.0)
    );
    println!("stopped    {} after {} iterations{resumed}; {} flights, {seconds:.1} s", o.stop, o.iterations, o.flights);
    println!("{}", line("start     ", &o.start_evaluation));
    println!("{}", line("tuned     ", &o.evaluation));
    let g = &o.gains;
    println!(
        "gains      kp_xy {:.3}  kd_xy {:.3}  kp_z {:.3}  kd_z {:.3}  k_rp {:.3}  k_yaw {:.3}  ki_xy {:.3}  ki_z {:.3}",
        g.kp_xy, g.kd_xy, g.kp_z, g.kd_z, g.k_rp, g.k_yaw, g.ki_xy, g.ki_z
    );
    if let Some(path) = &args.search.out {
        println!("wrote      {} (a [controller] table for a scenario file or the env's overrides)", path.display());
    }
}
