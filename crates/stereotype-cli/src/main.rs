//! The `stereotype` command: flags in, parameters to the library crates, progress and files out.
//! No algorithms live here (ARCHITECTURE.md).

use std::io::Write;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;
mod util;

/// Stereotype: a pure-Rust stereo-vision toolkit and a camera-based typing system.
///
/// Stereotype reads the hands of the person who set it up, with their consent; it has no
/// hidden or covert modes.
#[derive(Debug, Parser)]
#[command(name = "stereotype", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    Info(cmd::info::Args),
    Convert(cmd::convert::Args),
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Info(a) => cmd::info::run(a),
        Command::Convert(a) => cmd::convert::run(a),
    }
}

fn main() -> ExitCode {
    // A panic is a bug in Stereotype, never the user's fault: one line, no backtrace.
    std::panic::set_hook(Box::new(|info| {
        let _ = writeln!(
            std::io::stderr(),
            "stereotype: internal error: {info} (please report this)"
        );
    }));
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        // clap exits 0 for --help / --version and 2 for usage errors.
        Err(e) => e.exit(),
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if util::is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "error: {e:#}");
            ExitCode::from(1)
        }
    }
}
