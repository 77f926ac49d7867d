//! Prints the ground truth of one frame as JSON:
//! `cargo run --release -p stereotype-sim --example truth -- quickstart 45`.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let name = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "quickstart".into());
    let frame: usize = std::env::args().nth(2).map_or(Ok(45), |s| s.parse())?;
    let sim = stereotype_sim::Simulator::new(&stereotype_sim::Scenario::resolve(&name)?, None)?;
    println!("{}", serde_json::to_string_pretty(&sim.truth(frame))?);
    Ok(())
}
