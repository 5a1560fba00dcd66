//! `quadzen`: fly scenarios, reproduce the paper's Table I, identify drag, serve envs.
//! Each subcommand's module has an `exec` taking its parsed arguments.

mod blueprint;
mod cli;
mod csv_log;
mod echo;
mod eval;
mod fly;
mod identify;
mod router;
mod scenarios;
mod search_args;
mod serve;
mod servers;
mod speed_table;
mod tune;
mod viz;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    init_logging();
    let result = match cli.command {
        cli::Command::Fly(args) => fly::exec(&args),
        cli::Command::Eval(args) => eval::exec(&args),
        cli::Command::Identify(args) => identify::exec(&args),
        cli::Command::Tune(args) => tune::exec(&args),
        cli::Command::Serve(args) => serve::exec(&args),
        cli::Command::Echo(args) => echo::exec(&args),
        cli::Command::Blueprint(args) => blueprint::exec(&args),
        cli::Command::Router(args) => router::exec(&args),
        cli::Command::Servers(args) => servers::exec(&args),
        cli::Command::Scenarios => {
            for (name, _) in scenarios::BUILTIN {
                println!("{name}");
            }
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}

/// Logs to stderr; `RUST_LOG` overrides the default (ours at info, Zenoh's at warn).
fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("quadzen=info,zenoh=warn"));
    let _ = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).try_init();
}
