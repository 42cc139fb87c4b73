//! `report.html` in a real headless Chromium (Playwright driving it,
//! `tests/python/browser_report.py`): the sweep report and the worst-case
//! report load from disk with no console error and no request leaving the
//! file, their images decode, their tables have the rows report.md has and
//! sort on a header click, and the screenshot is not blank.
//!
//! Needs `RLED_PYTHON` (default `python3`) with playwright, and Chromium at
//! `RLED_CHROMIUM` (default `/usr/bin/chromium`). Without them the tests
//! are reported as ignored, with the reason; with `RLED_REQUIRE_BROWSER=1`
//! (set by `.ci/run`, which installs both) they fail instead.

mod common;

use common::{describe, make_documented_files, root, s, tmpdir};
use std::path::{Path, PathBuf};
use std::process::Command;

fn python() -> String {
    std::env::var("RLED_PYTHON").unwrap_or_else(|_| "python3".into())
}

fn chromium() -> PathBuf {
    std::env::var_os("RLED_CHROMIUM").map_or_else(|| PathBuf::from("/usr/bin/chromium"), PathBuf::from)
}

fn missing() -> Option<String> {
    if !chromium().exists() {
        return Some(format!("no Chromium at {} (set RLED_CHROMIUM)", chromium().display()));
    }
    let py = python();
    match Command::new(&py).args(["-c", "import playwright.sync_api"]).output() {
        Ok(o) if o.status.success() => None,
        Ok(_) => Some(format!("{py} lacks playwright")),
        Err(e) => Some(format!("no {py} ({e})")),
    }
}

/// The body-row count of each table of a markdown report, in order.
fn markdown_table_rows(md: &str) -> Vec<usize> {
    let mut counts = Vec::new();
    let mut block = 0;
    for line in md.lines().chain(std::iter::once("")) {
        if line.starts_with('|') {
            block += 1;
        } else if block > 0 {
            // A header, its separator, then the body.
            counts.push(block - 2);
            block = 0;
        }
    }
    counts
}

fn open_in_chromium(report_dir: &Path) -> Result<(), String> {
    let md = std::fs::read_to_string(report_dir.join("report.md")).map_err(|e| e.to_string())?;
    let rows: Vec<String> = markdown_table_rows(&md).iter().map(|n| n.to_string()).collect();
    let script = root().join("tests").join("python").join("browser_report.py");
    let shot = report_dir.join("screenshot.png");
    let o = Command::new(python())
        .arg(&script)
        .arg(chromium())
        .arg(report_dir.join("report.html"))
        .arg(rows.join(","))
        .arg(&shot)
        .output()
        .map_err(|e| e.to_string())?;
    if o.status.success() {
        Ok(())
    } else {
        Err(format!("{} on {}:\n{}", s(&script), report_dir.display(), describe(&o)))
    }
}

fn the_reports_open_in_chromium() -> Result<(), String> {
    let dir = tmpdir("browser");
    make_documented_files(&dir)?;
    open_in_chromium(&dir.join("results").join("mc_robust_box50_report"))?;
    open_in_chromium(&dir.join("results").join("mc_robust_box50_worst-e_tail_max_report"))?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

fn main() -> std::process::ExitCode {
    common::run_requiring(missing(), "RLED_REQUIRE_BROWSER", vec![("the_reports_open_in_chromium", the_reports_open_in_chromium)])
}
