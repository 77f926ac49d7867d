//! Times writing a recording (render + PNG + truth): `cargo run --release -p stereotype-sim
//! --example record -- quickstart 1.0 /tmp/rec` (scenario, seconds, folder).

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut a = std::env::args().skip(1);
    let name = a.next().unwrap_or_else(|| "quickstart".into());
    let seconds: f64 = a.next().map_or(Ok(1.0), |s| s.parse())?;
    let dir = std::path::PathBuf::from(a.next().unwrap_or_else(|| "/tmp/stereotype-rec".into()));
    let mut sc = stereotype_sim::Scenario::resolve(&name)?;
    sc.seconds = seconds;
    let t0 = std::time::Instant::now();
    let sim = stereotype_sim::Simulator::new(&sc, None)?;
    let setup = t0.elapsed().as_secs_f64();
    std::fs::create_dir_all(&dir)?;
    let t1 = std::time::Instant::now();
    stereotype_sim::recording::write(&sim, &dir, &Default::default(), &mut |_, _| {})?;
    let write = t1.elapsed().as_secs_f64();
    println!(
        "{name}: {} frames, setup {setup:.2} s, write {write:.2} s ({:.1} stereo frames/s)",
        sim.frames,
        sim.frames as f64 / write
    );
    Ok(())
}
