//! Writes a preview PNG (left | right | depth) of one frame of a scenario:
//! `cargo run --release -p stereotype-sim --example preview -- quickstart 30 /tmp/preview.png`.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("quickstart", String::as_str);
    let frame: usize = args.get(2).map_or(Ok(30), |s| s.parse())?;
    let out = args.get(3).map_or("preview.png", String::as_str);
    let sc = stereotype_sim::Scenario::resolve(name)?;
    let sim = stereotype_sim::Simulator::new(&sc, None)?;
    let t = std::time::Instant::now();
    let img = stereotype_sim::recording::preview(&sim, frame.min(sim.frames - 1));
    eprintln!("rendered in {:?}", t.elapsed());
    stereotype_core::io::save(out, &img.view())?;
    Ok(())
}
