//! Times one stereo frame, in wall time and in process CPU time (useful on a loaded machine):
//! `cargo run --release -p stereotype-sim --example timing -- quickstart`.

/// Process user + system CPU seconds from /proc/self/stat (Linux; 0 elsewhere).
fn cpu_s() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = s.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = after.split_whitespace().collect();
    let tick = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let name = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "quickstart".into());
    let n: usize = std::env::args().nth(2).map_or(Ok(10), |s| s.parse())?;
    let sc = stereotype_sim::Scenario::resolve(&name)?;
    let t0 = std::time::Instant::now();
    let sim = stereotype_sim::Simulator::new(&sc, None)?;
    // Set-up includes the per-rig ray tables (one undistortion per sample).
    println!("set-up {:.1} ms", t0.elapsed().as_secs_f64() * 1e3);
    let (t, c) = (std::time::Instant::now(), cpu_s());
    // FNV-1a over every rendered byte: the same number before and after a renderer change
    // shows the output is bit-identical.
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    for i in 0..n {
        let f = sim.render((i * 7) % sim.frames);
        for row in f.left.rows().chain(f.right.rows()) {
            for b in row.iter().flatten() {
                hash = (hash ^ u64::from(*b)).wrapping_mul(0x100_0000_01b3);
            }
        }
    }
    let (wall, cpu) = (
        t.elapsed().as_secs_f64() / n as f64,
        (cpu_s() - c) / n as f64,
    );
    println!(
        "{name}: {}x{} {} spp: {:.1} ms wall, {:.1} ms CPU per stereo frame ({} threads), output hash {hash:016x}",
        sim.rig.left.width,
        sim.rig.left.height,
        sc.sensor.spp,
        wall * 1e3,
        cpu * 1e3,
        rayon::current_num_threads()
    );
    Ok(())
}
