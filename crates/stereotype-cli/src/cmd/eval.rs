//! `stereotype eval …`: accuracy evaluations, one subcommand each.

use crate::cmd::eval_stereo;

/// Evaluate against ground truth.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(Debug, clap::Subcommand)]
enum What {
    /// Stereo matching on scenes with ground-truth disparity.
    Stereo(eval_stereo::Args),
}

/// Runs `stereotype eval`.
pub fn run(a: Args) -> anyhow::Result<()> {
    match a.what {
        What::Stereo(s) => eval_stereo::run(s),
    }
}
