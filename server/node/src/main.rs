//! `quadzen`: fly scenarios, reproduce the paper's Table I.

mod cli;
mod csv_log;
mod eval;
mod fly;
mod identify;
mod scenarios;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    let result = match cli.command {
        cli::Command::Fly(args) => fly::run(&args),
        cli::Command::Eval(args) => eval::run(&args),
        cli::Command::Identify(args) => identify::run(&args),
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
