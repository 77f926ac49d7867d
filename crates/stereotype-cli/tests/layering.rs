//! The dependency arrows between our crates point down only (DESIGN.md §2, STYLE.md §3.2).
//!
//! Reads `cargo metadata` and fails on any edge between `stereotype-*` crates that the table
//! below does not allow. Dev-dependencies may add `stereotype-testkit` anywhere, and
//! `stereotype-sim` for the typing crate's end-to-end tests.

use std::collections::{BTreeMap, BTreeSet};

/// Allowed normal (and build) dependencies of each crate, from DESIGN.md's layering.
fn allowed() -> BTreeMap<&'static str, BTreeSet<&'static str>> {
    let t: &[(&str, &[&str])] = &[
        ("stereotype-core", &[]),
        ("stereotype-testkit", &["stereotype-core"]),
        ("stereotype-geom", &["stereotype-core"]),
        ("stereotype-calib", &["stereotype-core", "stereotype-geom"]),
        ("stereotype-features", &["stereotype-core"]),
        ("stereotype-detect", &["stereotype-core"]),
        // Keyboard layouts (built-in, KLE, QMK): shared by the simulator and the typing system,
        // so it sits in the vision layer on core alone.
        ("stereotype-layout", &["stereotype-core"]),
        (
            "stereotype-stereo",
            &["stereotype-core", "stereotype-geom", "stereotype-calib"],
        ),
        (
            "stereotype-odometry",
            &[
                "stereotype-core",
                "stereotype-geom",
                "stereotype-calib",
                "stereotype-features",
            ],
        ),
        (
            "stereotype-sim",
            &[
                "stereotype-core",
                "stereotype-geom",
                "stereotype-calib",
                "stereotype-layout",
            ],
        ),
        (
            "stereotype-learn",
            &[
                "stereotype-core",
                "stereotype-layout",
                "stereotype-geom",
                "stereotype-calib",
                "stereotype-stereo",
            ],
        ),
        (
            "stereotype-typing",
            &[
                "stereotype-core",
                "stereotype-geom",
                "stereotype-calib",
                "stereotype-stereo",
                "stereotype-features",
                "stereotype-detect",
                "stereotype-learn",
                "stereotype-layout",
            ],
        ),
    ];
    let mut m: BTreeMap<_, _> = t
        .iter()
        .map(|(k, v)| (*k, v.iter().copied().collect()))
        .collect();
    // The CLI may use every crate except the dev-only testkit.
    let all: BTreeSet<_> = m
        .keys()
        .copied()
        .filter(|k| *k != "stereotype-testkit")
        .collect();
    m.insert("stereotype-cli", all);
    m
}

#[test]
fn dependencies_point_down_only() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../Cargo.toml");
    let out = std::process::Command::new(env!("CARGO"))
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
            "--manifest-path",
            root,
        ])
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).expect("metadata is JSON");
    let allowed = allowed();
    let mut bad = Vec::new();
    let mut seen = 0;
    for pkg in meta["packages"].as_array().expect("packages") {
        let name = pkg["name"].as_str().unwrap_or_default();
        if !name.starts_with("stereotype-") {
            continue;
        }
        seen += 1;
        let Some(ok) = allowed.get(name) else {
            bad.push(format!(
                "{name} is not in the layering table (add it to DESIGN.md and here)"
            ));
            continue;
        };
        for dep in pkg["dependencies"].as_array().expect("dependencies") {
            let dn = dep["name"].as_str().unwrap_or_default();
            if !dn.starts_with("stereotype-") {
                continue;
            }
            let dev = dep["kind"].as_str() == Some("dev");
            let fine = if dev {
                dn == "stereotype-testkit"
                    || ok.contains(dn)
                    || (name == "stereotype-typing" && dn == "stereotype-sim")
                    || (name == "stereotype-cli")
            } else {
                ok.contains(dn)
            };
            if !fine {
                bad.push(format!("{name} → {dn}{}", if dev { " (dev)" } else { "" }));
            }
        }
    }
    assert!(
        seen >= 3,
        "found only {seen} of our crates in cargo metadata"
    );
    assert!(
        bad.is_empty(),
        "dependency edges that DESIGN.md's layering does not allow:\n{}",
        bad.join("\n")
    );
}
