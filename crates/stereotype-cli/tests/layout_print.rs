//! `stereotype layout print` end to end: true scale, cap and outline pixels, the dpi chunk and
//! `--force`.
//!
//! The expected size is the analytic `(bounds + 2·(10 mm margin + border)) · dpi / 25.4` with
//! ±1 px for rounding; grey levels are the constants `stereotype_layout::print` draws with.

use std::path::Path;
use std::process::{Command, Output};

use stereotype_core::io;
use stereotype_layout::Layout;
use stereotype_layout::print::{CAP, INK};

fn stereotype(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stereotype"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("binary runs")
}

#[test]
fn prints_at_true_scale_with_caps_outlines_and_dpi() {
    let d = tempfile::tempdir().unwrap();
    let dpi = 120.0;
    let o = stereotype(
        &[
            "layout",
            "print",
            "--layout",
            "ansi-tkl",
            "--out",
            "kb.png",
            "--dpi",
            "120",
            "--border-mm",
            "25",
        ],
        d.path(),
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let img = io::read_gray8(d.path().join("kb.png")).unwrap();
    let layout = Layout::builtin("ansi-tkl").unwrap();
    let b = layout.bounds();
    let grow = 2.0 * (10.0 + 25.0);
    let want = ((b.w + grow) * dpi / 25.4, (b.h + grow) * dpi / 25.4);
    assert!(
        (img.width() as f64 - want.0).abs() <= 1.0,
        "{} vs {want:?}",
        img.width()
    );
    assert!(
        (img.height() as f64 - want.1).abs() <= 1.0,
        "{} vs {want:?}",
        img.height()
    );
    // Layout mm → pixel: the sheet starts 35 mm left of and above the key bounds.
    let s = 25.4 / dpi;
    let px = |u: f64, v: f64| {
        let x = ((u - b.u + 35.0) / s - 0.5).round() as usize;
        let y = ((v - b.v + 35.0) / s - 0.5).round() as usize;
        *img.get(x, y).unwrap()
    };
    for code in ["KeyG", "KeyH", "Space", "ArrowUp"] {
        let k = layout.key(code).unwrap();
        let (u, v) = k.center();
        assert_eq!(px(u, v), CAP, "{code} centre");
        // The outline band is 0.8..1.3 mm inside the key cell: sample its middle.
        assert_eq!(px(k.rect.u + 1.05, v), INK, "{code} left outline");
        assert_eq!(
            px(u, k.rect.v + k.rect.h - 1.05),
            INK,
            "{code} bottom outline"
        );
    }
    // The pHYs chunk says 120 dpi = 4724 pixels per metre, right after IHDR.
    let bytes = std::fs::read(d.path().join("kb.png")).unwrap();
    assert_eq!(&bytes[37..41], b"pHYs");
    assert_eq!(u32::from_be_bytes(bytes[41..45].try_into().unwrap()), 4724);
}

#[test]
fn refuses_to_overwrite_without_force() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("kb.png"), b"mine").unwrap();
    let args = [
        "layout", "print", "--layout", "numpad", "--out", "kb.png", "--dpi", "50",
    ];
    let o = stereotype(&args, d.path());
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--force"), "{err}");
    assert_eq!(std::fs::read(d.path().join("kb.png")).unwrap(), b"mine");
    let mut forced = args.to_vec();
    forced.push("--force");
    let o = stereotype(&forced, d.path());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(io::read_gray8(d.path().join("kb.png")).is_ok());
}

#[test]
fn bad_layouts_and_outputs_are_clear_errors() {
    let d = tempfile::tempdir().unwrap();
    let o = stereotype(
        &[
            "layout",
            "print",
            "--layout",
            "qwertz-99",
            "--out",
            "kb.png",
        ],
        d.path(),
    );
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("qwertz-99") && err.contains("ansi-104"),
        "{err}"
    );
    let o = stereotype(
        &["layout", "print", "--layout", "numpad", "--out", "kb.jpg"],
        d.path(),
    );
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains(".png"));
    assert!(!d.path().join("kb.png").exists() && !d.path().join("kb.jpg").exists());
}
