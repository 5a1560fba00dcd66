//! Command-line arguments.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use quadzen_sim::control::DragCoefficients;
use quadzen_sim::scenario::ControllerVariant;

/// `quadzen --version`: the package version and the build id (see `build.rs`), which clients
/// compare with a running server's.
pub const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (build ", env!("QUADZEN_BUILD_ID"), ")");

/// A quadrotor with rotor drag and the paper's flatness controller (Faessler et al., RA-L 2018).
#[derive(Debug, Parser)]
#[command(name = "quadzen", version = VERSION, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Fly one scenario with the flatness controller and print the tracking error.
    Fly(FlyArgs),
    /// Reproduce the layout of the paper's Table I: each trajectory under no drag
    /// compensation and the circle- and lemniscate-identified coefficients.
    Eval(EvalArgs),
    /// Identify the rotor-drag coefficients by Nelder-Mead on repeated flights (P §VI).
    Identify(crate::identify::IdentifyArgs),
    /// Tune the controller's gains by Nelder-Mead on training episodes (seeds below 1000).
    Tune(crate::tune::TuneArgs),
    /// Serve environments over Zenoh (make/reset/step/close), for the Python client.
    Serve(crate::serve::ServeArgs),
    /// Route between servers and clients on several hosts: a Zenoh router (same endpoint
    /// options as `serve`, loopback only by default).
    Router(crate::router::RouterArgs),
    /// List the servers reachable through an endpoint (a router or a server), with their
    /// capacity.
    Servers(crate::servers::ServersArgs),
    /// Answer queries with their own payload (the benchmark's round-trip floor).
    #[command(hide = true)]
    Echo(crate::echo::EchoArgs),
    /// Write the default rerun layout of some scenes to an .rrd file (for merging
    /// recordings).
    Blueprint(crate::blueprint::BlueprintArgs),
    /// List the built-in scenarios.
    Scenarios,
}

/// The controller variant on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ControllerArg {
    /// D = 0, k_h = 0.
    NoDrag,
    /// Compensates the scenario's (or `--drag`) coefficients.
    DragAware,
}

impl From<ControllerArg> for ControllerVariant {
    fn from(c: ControllerArg) -> Self {
        match c {
            ControllerArg::NoDrag => ControllerVariant::NoDrag,
            ControllerArg::DragAware => ControllerVariant::DragAware,
        }
    }
}

#[derive(Debug, Args)]
pub struct FlyArgs {
    /// A scenario file, or the name of a built-in scenario (`quadzen scenarios` lists them).
    #[arg(long, short)]
    pub scenario: String,
    /// Override the scenario's controller variant.
    #[arg(long, value_enum)]
    pub controller: Option<ControllerArg>,
    /// Drag coefficients for the drag-aware controller: dx,dy,dz,kh (implies drag-aware unless
    /// --controller says otherwise).
    #[arg(long, value_parser = parse_drag)]
    pub drag: Option<DragCoefficients>,
    /// Write one row per control step to this CSV file.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub viewer: ViewerArgs,
}

/// Viewing in rerun.
#[derive(Debug, Args)]
pub struct ViewerArgs {
    /// View the flight in rerun: `spawn` (start a viewer), `connect[=URL]` (a running one,
    /// default rerun+http://127.0.0.1:9876/proxy) or `save=PATH.rrd`.
    #[arg(long, value_name = "SINK")]
    pub rerun: Option<crate::viz::Sink>,
    /// Log every N-th control step (1: every step, at the control rate).
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub rerun_every: u32,
}

#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Scenarios to evaluate (files or built-in names); default: circle and lemniscate.
    #[arg(long, short)]
    pub scenario: Vec<String>,
    /// Print the table as JSON.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub viewer: ViewerArgs,
}

/// Parses `dx,dy,dz,kh`.
pub fn parse_drag(s: &str) -> Result<DragCoefficients, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 4 {
        return Err(format!("expected four comma-separated numbers dx,dy,dz,kh, got {} in `{s}`", parts.len()));
    }
    let mut x = [0.0; 4];
    for (i, (p, name)) in parts.iter().zip(["dx", "dy", "dz", "kh"]).enumerate() {
        x[i] = p.parse::<f64>().map_err(|e| format!("{name} = `{p}`: {e}"))?;
    }
    let d = DragCoefficients { dx: x[0], dy: x[1], dz: x[2], kh: x[3] };
    // The scenario's own check of `[controller] drag`: identified coefficients may be
    // negative (a fit, not a physical drag), and whatever a scenario file accepts, so does this.
    d.check("--drag").map_err(|e| e.to_string())?;
    Ok(d)
}
