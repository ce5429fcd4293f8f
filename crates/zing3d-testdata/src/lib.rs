//! Test support of zing3d, used by the tests and benchmarks of every crate (a dev-dependency only).
//!
//! - [`data_dir`] is `../shared/data` beside the repository: the real RGB-D sequences and reviewer
//!   answers. It is never copied into the repository (its licences forbid it), and a missing folder
//!   fails the test that needs it rather than skipping it.
//! - [`chromium_or_skip`] finds headless Chromium for the page tests, and [`headless_chromium`] is the
//!   one command line they run it with.

#![deny(missing_docs)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// Set to `1` to skip the tests that drive headless Chromium where it is not installed.
pub const SKIP_BROWSER_ENV: &str = "ZING3D_SKIP_BROWSER_TESTS";

/// Overrides where Chromium is looked for.
pub const CHROMIUM_ENV: &str = "ZING3D_CHROMIUM";

/// `../shared/data` beside the repository.
///
/// # Panics
/// When the folder (its `README.md`) is missing, with a message saying where it was expected: the
/// real-data tests never skip silently.
#[must_use]
pub fn data_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    assert!(
        dir.join("README.md").is_file(),
        "the shared test data is missing: expected {} (its README.md) next to the repository",
        dir.display()
    );
    dir
}

/// One sequence of [`data_dir`] (`"icl_livingroom1"`, `"7scenes_redkitchen"`, ...).
///
/// # Panics
/// When the data folder or the sequence is missing.
#[must_use]
pub fn dataset(name: &str) -> PathBuf {
    let dir = data_dir().join(name);
    assert!(dir.is_dir(), "the shared test data has no {name}: expected {}", dir.display());
    dir
}

/// Headless Chromium: `$ZING3D_CHROMIUM`, `/usr/bin/chromium`, or `chromium` on `PATH`.
#[must_use]
pub fn find_chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(CHROMIUM_ENV) {
        return Some(PathBuf::from(p));
    }
    let fixed = Path::new("/usr/bin/chromium");
    if fixed.is_file() {
        return Some(fixed.to_path_buf());
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join("chromium")).find(|p| p.is_file())
}

/// The Chromium binary, or `None` (after saying so on stderr) when `test` is to be skipped because
/// Chromium is missing and [`SKIP_BROWSER_ENV`] is `1`.
///
/// # Panics
/// When Chromium is missing and the skip is not asked for, with how to install it.
#[must_use]
pub fn chromium_or_skip(test: &str) -> Option<PathBuf> {
    if let Some(p) = find_chromium() {
        return Some(p);
    }
    if std::env::var(SKIP_BROWSER_ENV).is_ok_and(|v| v == "1") {
        eprintln!("{test}: SKIPPED: no chromium found and {SKIP_BROWSER_ENV}=1");
        return None;
    }
    panic!(
        "{test} needs headless Chromium, which was not found (looked at ${CHROMIUM_ENV}, /usr/bin/chromium \
         and `chromium` on PATH). Install Debian's chromium: `apt-get install -y --no-install-recommends \
         chromium` (CI's .ci/run does this), or set {SKIP_BROWSER_ENV}=1 to skip it."
    );
}

/// The flags of every headless Chromium run of the page tests: the new headless mode, no sandbox (the
/// tests may run as root), WebGL in software through SwiftShader, no shared-memory folder, nothing in the
/// background (network, component updates, sync, extensions, first-run and default-browser pages), no
/// scrollbars in screenshots, no sound.
pub const HEADLESS_CHROMIUM_ARGS: [&str; 13] = [
    "--headless=new",
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-dev-shm-usage",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--no-first-run",
    "--no-default-browser-check",
    "--hide-scrollbars",
    "--mute-audio",
];

/// The headless Chromium command of the page tests: `bin` (from [`chromium_or_skip`]) with
/// [`HEADLESS_CHROMIUM_ARGS`], its profile in `profile` (use a fresh folder per run), a window of
/// `window_px` (width, height) and `virtual_time_budget_ms` of virtual time for the page before Chromium
/// captures it. The caller adds what to capture (`--dump-dom`, `--screenshot=PATH`), any other flags, and
/// the URL last, then runs it.
#[must_use]
pub fn headless_chromium(
    bin: &Path,
    profile: &Path,
    window_px: (u32, u32),
    virtual_time_budget_ms: u32,
) -> Command {
    let mut cmd = Command::new(bin);
    cmd.args(HEADLESS_CHROMIUM_ARGS)
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--window-size={},{}", window_px.0, window_px.1))
        .arg(format!("--virtual-time-budget={virtual_time_budget_ms}"));
    cmd
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headless_chromium_has_the_shared_flags_then_the_run_s_own() {
        let cmd = headless_chromium(Path::new("/bin/chromium"), Path::new("/tmp/p 1"), (1200, 800), 8000);
        assert_eq!(cmd.get_program(), "/bin/chromium");
        let args: Vec<String> = cmd.get_args().map(|a| a.to_string_lossy().into_owned()).collect();
        assert_eq!(args[..HEADLESS_CHROMIUM_ARGS.len()], HEADLESS_CHROMIUM_ARGS);
        assert_eq!(
            args[HEADLESS_CHROMIUM_ARGS.len()..],
            ["--user-data-dir=/tmp/p 1", "--window-size=1200,800", "--virtual-time-budget=8000"]
        );
    }
}
