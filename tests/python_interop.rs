//! Python interop: every ```python snippet of README.md and docs/*.md runs
//! against files rled has just written, and the files hold to the column
//! tables of docs/results.md (names, types, nullability) as pyarrow and
//! polars read them (`tests/python/check_docs.py`).
//!
//! The Python is `RLED_PYTHON` (default `python3`), with pyarrow, polars,
//! matplotlib and the rled package (`pip install ./python`), whose
//! examples in docs/python.md run here too.
//! Without them the test is reported as ignored, with the reason; with
//! `RLED_REQUIRE_PYTHON=1` (set by `.ci/run`, which makes the venv) it
//! fails instead.

mod common;

use common::{describe, make_documented_files, root, s, tmpdir};
use std::process::Command;

fn python() -> String {
    std::env::var("RLED_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// Why the Python cannot run the check, if it cannot.
fn missing() -> Option<String> {
    let py = python();
    match Command::new(&py).args(["-c", "import pyarrow, polars, matplotlib, rled"]).output() {
        Ok(o) if o.status.success() => None,
        Ok(o) => Some(format!(
            "{py} lacks pyarrow, polars, matplotlib or the rled package (pip install ./python; docs/python.md) ({})",
            String::from_utf8_lossy(&o.stderr).trim().lines().last().unwrap_or("")
        )),
        Err(e) => Some(format!("no {py} ({e})")),
    }
}

fn documented_python_runs_and_schemas_hold() -> Result<(), String> {
    let dir = tmpdir("python-docs");
    make_documented_files(&dir)?;
    let script = root().join("tests").join("python").join("check_docs.py");
    let o = Command::new(python()).arg(&script).arg(root()).arg(&dir).output().map_err(|e| e.to_string())?;
    if !o.status.success() {
        return Err(format!("{} failed:\n{}", s(&script), describe(&o)));
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

fn main() -> std::process::ExitCode {
    common::run_requiring(
        missing(),
        "RLED_REQUIRE_PYTHON",
        vec![("documented_python_runs_and_schemas_hold", documented_python_runs_and_schemas_hold)],
    )
}
