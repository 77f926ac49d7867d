//! `stereotype layout print`: a printable keyboard at true scale.

use std::path::PathBuf;

use anyhow::{Context, bail};
use stereotype_core::io;
use stereotype_layout::Layout;
use stereotype_layout::print::{PrintParams, render, with_phys_chunk};

use crate::util;

/// Keyboard layouts: print one to type on.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: LayoutCommand,
}

#[derive(Debug, clap::Subcommand)]
enum LayoutCommand {
    Print(PrintArgs),
}

/// Draw a keyboard layout at true scale, for printing and typing on.
///
/// The PNG holds key outlines with legends inside a textured border that the typing system
/// registers by its features. Print it at 100 % ("actual size", no "fit to page"); the 100 mm
/// scale bar under the keys checks the printer kept the scale. The file records its dpi (PNG
/// pHYs chunk).
///
/// Examples:
///   stereotype layout print --layout ansi-104 --out keyboard.png --dpi 300
///   stereotype layout print --layout my-kle.json --out kb.png --dpi 150 --border-mm 40 --force
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
struct PrintArgs {
    /// A built-in layout (ansi-104, ansi-tkl, iso-105, numpad, printable) or a layout file
    /// (layout.json, KLE raw JSON, QMK info.json).
    #[arg(long)]
    layout: String,
    /// Output PNG.
    #[arg(long)]
    out: PathBuf,
    /// Resolution in dots per inch.
    #[arg(long, default_value_t = 300.0)]
    dpi: f64,
    /// Width of the textured border around the keys, in mm.
    #[arg(long, default_value_t = PrintParams::default().border_mm)]
    border_mm: f64,
    /// Seed of the border texture.
    #[arg(long, default_value_t = PrintParams::default().seed)]
    seed: u64,
    /// Leave the key legends out.
    #[arg(long)]
    no_legends: bool,
    /// Overwrite --out if it exists.
    #[arg(long)]
    force: bool,
}

/// Runs `stereotype layout …`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        LayoutCommand::Print(a) => print(a),
    }
}

fn print(a: PrintArgs) -> anyhow::Result<()> {
    if !(a.dpi.is_finite() && a.dpi >= 10.0 && a.dpi <= 2400.0) {
        bail!("--dpi {}: expected 10 to 2400 dots per inch", a.dpi);
    }
    let ext = a
        .out
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if ext != "png" {
        bail!(
            "--out {}: expected a .png file (it carries the dpi)",
            a.out.display()
        );
    }
    util::check_output(&a.out, a.force)?;
    let layout = Layout::resolve(&a.layout).with_context(|| format!("--layout {}", a.layout))?;
    let params = PrintParams {
        border_mm: a.border_mm,
        seed: a.seed,
        legends: !a.no_legends,
        ..PrintParams::at_dpi(a.dpi)
    };
    // A parameter error names the field (`border_mm = -1: …`), which is the flag's name.
    let sheet = render(&layout, &params).map_err(|e| anyhow::anyhow!("{e}"))?;
    io::save(&a.out, &sheet.image.view())?;
    // Add the dpi to the file the encoder wrote, then replace it in one rename.
    let bytes = std::fs::read(&a.out).with_context(|| format!("reading {}", a.out.display()))?;
    let with_dpi = with_phys_chunk(&bytes, a.dpi)
        .with_context(|| format!("{}: not the PNG stream expected", a.out.display()))?;
    let name = a
        .out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = a.out.with_file_name(format!(".{name}.dpi.tmp"));
    std::fs::write(&tmp, &with_dpi).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &a.out).with_context(|| format!("writing {}", a.out.display()))?;
    let (w, h) = (sheet.image.width(), sheet.image.height());
    println!(
        "{}: {} keys of `{}`, {w}x{h} px at {} dpi = {:.1} x {:.1} mm; print at 100 % (actual size)",
        a.out.display(),
        layout.keys().len(),
        layout.name,
        a.dpi,
        w as f64 * sheet.mm_per_px,
        h as f64 * sheet.mm_per_px,
    );
    Ok(())
}
