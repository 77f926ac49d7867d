//! Accuracy and confusion of a model folder on a dataset folder, per recording and in total,
//! scored on the inference path ([`PressVerifier::score_patch`], i.e. `FastPressNet`):
//! `cargo run --release -p stereotype-learn --example eval -- MODEL DS [--split val]`.

use std::collections::BTreeMap;

use stereotype_learn::{PatchDataset, PressLabel, PressVerifier};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 {
        return Err("usage: eval MODEL DS [--split train|val]".into());
    }
    let split = args
        .iter()
        .position(|a| a == "--split")
        .and_then(|i| args.get(i + 1))
        .cloned();
    let mut v = PressVerifier::load(&args[0])?;
    let ds = PatchDataset::load(&args[1])?;
    let mut per: BTreeMap<String, [[usize; 3]; 3]> = BTreeMap::new();
    for (s, info) in ds.samples.iter().zip(&ds.manifest.samples) {
        if split.as_ref().is_some_and(|sp| *sp != info.split) {
            continue;
        }
        let p = v.score_patch(&s.patch)?;
        let scen = ds
            .manifest
            .recordings
            .iter()
            .find(|r| r.name == info.recording)
            .map_or("?", |r| r.scenario.as_str());
        let key = format!("{} ({scen}, {})", info.recording, info.split);
        per.entry(key).or_default()[s.label.index()][p.label().index()] += 1;
    }
    let mut total = [[0usize; 3]; 3];
    println!(
        "{:<40} {:>6} {:>8}   confusion rows truth hover/rest/press, columns predicted",
        "recording", "n", "accuracy"
    );
    for (k, c) in &per {
        let n: usize = c.iter().flatten().sum();
        let ok: usize = (0..3).map(|i| c[i][i]).sum();
        println!(
            "{k:<40} {n:>6} {:>8.3}   {c:?}",
            ok as f64 / n.max(1) as f64
        );
        for i in 0..3 {
            for j in 0..3 {
                total[i][j] += c[i][j];
            }
        }
    }
    let n: usize = total.iter().flatten().sum();
    let ok: usize = (0..3).map(|i| total[i][i]).sum();
    println!(
        "{:<40} {n:>6} {:>8.3}   {total:?}",
        "all",
        ok as f64 / n.max(1) as f64
    );
    let names: Vec<&str> = PressLabel::ALL.iter().map(|l| l.name()).collect();
    println!("classes {names:?}");
    Ok(())
}
