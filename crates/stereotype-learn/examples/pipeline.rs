//! The dataset → train → score pipeline without the CLI (for measuring on real recordings):
//! `cargo run --profile test -p stereotype-learn --example pipeline -- OUT EPOCHS REC...`
//! (recordings whose name starts with `val-` go to validation).

use std::path::PathBuf;
use std::time::Instant;

use stereotype_learn::{
    ArchSpec, DatasetParams, InputSpec, ModelSpec, PressNet, TrainEvent, TrainParams,
    build_dataset, preview_grid, train,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 {
        return Err("usage: pipeline OUT EPOCHS REC...".into());
    }
    let out = PathBuf::from(&args[0]);
    let epochs: usize = args[1].parse()?;
    let recs: Vec<PathBuf> = args[2..].iter().map(PathBuf::from).collect();
    let val: Vec<String> = recs
        .iter()
        .filter_map(|r| r.file_name().map(|n| n.to_string_lossy().to_string()))
        .filter(|n| n.starts_with("val-"))
        .collect();
    let t0 = Instant::now();
    let params = DatasetParams {
        val_recordings: val,
        ..DatasetParams::default()
    };
    let ds = build_dataset(&recs, &params, |_| {})?;
    println!(
        "dataset: {} samples in {:.1} s, counts {:?}",
        ds.samples.len(),
        t0.elapsed().as_secs_f64(),
        ds.manifest.counts
    );
    ds.save(out.join("ds"))?;
    let grid = preview_grid(&ds.samples[..ds.samples.len().min(32)], 8);
    stereotype_core::io::save(out.join("raw.png"), &grid.view())?;
    let (tr, va) = ds.split();
    let mut net = PressNet::new(ModelSpec::new(InputSpec::default(), ArchSpec::default()), 0)?;
    let t1 = Instant::now();
    let rep = train(
        &mut net,
        &tr,
        &va,
        &TrainParams {
            epochs,
            ..TrainParams::default()
        },
        |e| {
            if let TrainEvent::Epoch(s) = e {
                println!("{s:?}");
            }
        },
    )?;
    println!(
        "trained in {:.1} s; best epoch {}; confusion {:?} on {}",
        t1.elapsed().as_secs_f64(),
        rep.best_epoch,
        rep.confusion,
        rep.confusion_set
    );
    net.save(out.join("model"))?;
    Ok(())
}
