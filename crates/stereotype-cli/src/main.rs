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
    Disparity(cmd::disparity::Args),
    Eval(cmd::eval::Args),
    Bench(cmd::bench::Args),
    Match(cmd::match_cmd::Args),
    FindObject(cmd::find_object::Args),
    Detect(cmd::detect::Args),
    Hands(cmd::hands::Args),
    Calibrate(cmd::calibrate::Args),
    Rectify(cmd::rectify::Args),
    Undistort(cmd::undistort::Args),
    Simulate(cmd::simulate::Args),
    Type(cmd::type_cmd::Args),
    Demo(cmd::demo::Args),
    Dataset(cmd::dataset::Args),
    Train(cmd::train::Args),
    Layout(cmd::layout::Args),
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Info(a) => cmd::info::run(a),
        Command::Convert(a) => cmd::convert::run(a),
        Command::Disparity(a) => cmd::disparity::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Bench(a) => cmd::bench::run(a),
        Command::Match(a) => cmd::match_cmd::run(a),
        Command::FindObject(a) => cmd::find_object::run(a),
        Command::Detect(a) => cmd::detect::run(a),
        Command::Hands(a) => cmd::hands::run(a),
        Command::Calibrate(a) => cmd::calibrate::run(a),
        Command::Rectify(a) => cmd::rectify::run(a),
        Command::Undistort(a) => cmd::undistort::run(a),
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::Type(a) => cmd::type_cmd::run(a),
        Command::Demo(a) => cmd::demo::run(a),
        Command::Dataset(a) => cmd::dataset::run(a),
        Command::Train(a) => cmd::train::run(a),
        Command::Layout(a) => cmd::layout::run(a),
    }
}

fn main() -> ExitCode {
    // A panic is a bug in Stereotype, never the user's fault: one line, no backtrace.
    std::panic::set_hook(Box::new(|info| {
        // `println!` panics when stdout is a closed pipe (`stereotype … | head`): that is the
        // reader's choice, not an error, so end quietly with status 0.
        let payload = info.payload();
        let msg = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or_default();
        if msg.contains("failed printing to stdout") && msg.contains("Broken pipe") {
            std::process::exit(0);
        }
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
