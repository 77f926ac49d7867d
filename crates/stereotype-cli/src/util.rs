//! Small helpers shared by the subcommands: output files, broken pipes, progress bars.

use std::path::Path;

use anyhow::{Context, bail};

/// Whether an error (anywhere in its chain) is a closed stdout: then we exit quietly.
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// Refuses an existing `path` unless `force` (nothing is created: for checks made before the
/// work whose output is written only at the end).
///
/// # Errors
/// `path` exists and `force` is false; the message names it and `--force`.
pub fn refuse_overwrite(path: &Path, force: bool) -> anyhow::Result<()> {
    if path.exists() && !force {
        bail!(
            "{} already exists; pass --force to overwrite it",
            path.display()
        );
    }
    Ok(())
}

/// Refuses to replace an existing file unless `force` is set: nothing the user made is
/// overwritten without asking.
pub fn check_output(path: &Path, force: bool) -> anyhow::Result<()> {
    refuse_overwrite(path, force)?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating folder {}", dir.display()))?;
    }
    Ok(())
}

/// A progress bar on stderr for `n` steps, hidden when stderr is not a terminal.
#[allow(dead_code)]
pub fn progress(n: u64, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(n);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg:>12} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

/// The last component of a folder path (a recording's name), or the whole path when it has none.
pub fn folder_name(dir: &Path) -> String {
    dir.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| dir.display().to_string())
}

/// Writes `value` as pretty JSON and a newline to `path`, or to stdout when `path` is `-`
/// (the `--json` flag of every command).
///
/// # Errors
/// Serialisation, or writing the file or stdout (a closed pipe included, see
/// [`is_broken_pipe`]).
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> anyhow::Result<()> {
    use std::io::Write;
    let text = serde_json::to_string_pretty(value)? + "\n";
    if path.as_os_str() == "-" {
        std::io::stdout().lock().write_all(text.as_bytes())?;
    } else {
        std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
