//! `stereotype eval …`: accuracy evaluations, one subcommand each.

use crate::cmd::{eval_hands, eval_stereo, eval_typing};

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
    /// Key events against a recording's ground truth (DESIGN.md §4 typing metrics).
    Typing(eval_typing::Args),
    /// The MediaPipe hand models on simulated clips against the simulator's fingertip truth.
    Hands(eval_hands::Args),
}

/// Runs `stereotype eval`.
pub fn run(a: Args) -> anyhow::Result<()> {
    match a.what {
        What::Stereo(s) => eval_stereo::run(s),
        What::Typing(t) => eval_typing::run(t),
        What::Hands(h) => eval_hands::run(h),
    }
}
