//! Helpers shared by the integration tests.
#![allow(dead_code)]

use rled::ArmParams;
use rled::Scenario;
use std::path::PathBuf;

/// SplitMix64: a tiny deterministic generator for test inputs.
pub struct TestRng(pub u64);

impl TestRng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
    /// Every parameter of the paper's arm scaled by a factor in [0.5, 1.5].
    pub fn params(&mut self) -> ArmParams<f64> {
        let nominal = ArmParams::paper_nominal().to_array();
        ArmParams::from_array(nominal.map(|v| v * self.uniform(0.5, 1.5)))
    }
}

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn scenario_text(name: &str) -> String {
    std::fs::read_to_string(root().join("scenarios").join(format!("{name}.toml"))).expect("scenario file")
}

/// A scenario file's text with each `(from, to)` replacement applied
/// (each `from` must occur, so a test cannot silently test nothing).
pub fn edited(name: &str, edits: &[(&str, &str)]) -> String {
    let mut text = scenario_text(name);
    for (from, to) in edits {
        assert!(text.contains(from), "{name}.toml has no `{from}`");
        text = text.replacen(from, to, 1);
    }
    text
}

pub fn parse(text: &str) -> Scenario {
    Scenario::parse(text, "test").unwrap_or_else(|e| panic!("{e}"))
}

/// Edits that make the robust controller's bounding condition (47) hold along
/// a whole run: a horizontal arm (g = 0), a slow small trajectory, small ε and
/// a ρ_E above ‖w_E‖ (apply to paper_fig2 or mc_robust_box50).
pub const BOUNDED_ROBUST_EDITS: [(&str, &str); 6] = [
    ("g = 9.81", "g = 0.0"),
    ("joint1 = [{ amp = 1.0, freq = 1.0 }]", "joint1 = [{ amp = 0.3, freq = 0.5 }]"),
    ("joint2 = [{ amp = 1.0, freq = 1.0 }]", "joint2 = [{ amp = 0.2, freq = 0.7 }]"),
    ("eps_l = 1.0", "eps_l = 0.01"),
    ("eps_e = 10.0", "eps_e = 0.01"),
    ("zeta = [40.0, 0.0, 0.0]", "zeta = [4.0, 2.0, 0.0]"),
];

/// A test for [`run_requiring`]: Err (or a panic) fails it.
pub type TestFn = fn() -> Result<(), String>;

/// Runs `tests` with a harness that can report them as ignored: when the
/// machine lacks what they need (`missing` says what), they are ignored —
/// visibly, in the summary — unless `require_var=1` is set, and then they
/// fail. `missing` is None when they can run.
pub fn run_requiring(missing: Option<String>, require_var: &'static str, tests: Vec<(&'static str, TestFn)>) -> std::process::ExitCode {
    use libtest_mimic::{Arguments, Completion, Failed, Trial};
    let args = Arguments::from_args();
    let required = std::env::var(require_var).is_ok_and(|v| v == "1");
    if let Some(why) = &missing {
        if required {
            eprintln!("{require_var}=1, but {why}: these tests fail");
        } else {
            eprintln!("ignoring these tests: {why} (set {require_var}=1 to make that a failure)");
        }
    }
    let trials = tests
        .into_iter()
        .map(|(name, f)| {
            let missing = missing.clone();
            // Ignored at run time, so that the reason stands beside each
            // test in the harness's output ("ignored (no usable GPU …)").
            Trial::ignorable_test(name, move || match &missing {
                Some(why) if required => Err(Failed::from(format!("{require_var}=1 but {why}"))),
                Some(why) => Ok(Completion::ignored_with(format!("{why}; {require_var}=1 makes that a failure"))),
                None => f().map(|()| Completion::Completed).map_err(Failed::from),
            })
        })
        .collect();
    libtest_mimic::run(&args, trials).exit_code()
}

/// The `rled` binary under test, to be given arguments.
pub fn rled() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_rled"))
}

/// `rled` with `args`, run to completion.
pub fn run(args: &[&str]) -> std::process::Output {
    rled().args(args).output().unwrap()
}

/// [`rled_with`], under the name the CLI tests use beside [`run`].
pub fn run_env(args: &[&str], env: &[(&str, &str)]) -> std::process::Output {
    rled_with(args, env)
}

/// The names in folder `d`, sorted.
pub fn files(d: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

/// `rled` with `args` and the environment `env`, run to completion.
pub fn rled_with(args: &[&str], env: &[(&str, &str)]) -> std::process::Output {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_rled"));
    c.args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("run rled")
}

/// Exit status and both streams, for an assertion's message.
pub fn describe(o: &std::process::Output) -> String {
    format!("status {:?}\nstdout: {}\nstderr: {}", o.status, String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

pub fn ok(o: &std::process::Output) {
    assert!(o.status.success(), "{}", describe(o));
}

/// Exit status 2 with a message containing `needle`, and no panic.
pub fn refused(o: &std::process::Output, needle: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{}", describe(o));
    assert!(err.contains(needle), "stderr lacks {needle:?}:\n{}", describe(o));
    assert!(!err.contains("panicked"), "{}", describe(o));
}

/// A test's own folder under the system's temporary directory, removed
/// when the test passes and kept, for a look, when it fails (a panic).
pub struct TempDir(PathBuf);

impl TempDir {
    /// A fresh, empty folder `rled-NAME-PID` (one per test binary's process).
    pub fn new(name: &str) -> TempDir {
        let d = std::env::temp_dir().join(format!("rled-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        TempDir(d)
    }
}

impl std::ops::Deref for TempDir {
    type Target = std::path::Path;
    fn deref(&self) -> &std::path::Path {
        &self.0
    }
}

impl AsRef<std::path::Path> for TempDir {
    fn as_ref(&self) -> &std::path::Path {
        &self.0
    }
}

impl AsRef<std::ffi::OsStr> for TempDir {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.0.as_os_str()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// A fresh, empty folder for one test (one per test binary's process),
/// removed when the test passes.
pub fn tmpdir(name: &str) -> TempDir {
    TempDir::new(&format!("test-{name}"))
}

pub fn s(p: &std::path::Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

/// `rled args` in `dir`; an error with both streams if it fails.
pub fn rled_in(dir: &std::path::Path, args: &[&str]) -> Result<(), String> {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_rled")).args(args).current_dir(dir).output().map_err(|e| e.to_string())?;
    if o.status.success() {
        Ok(())
    } else {
        Err(format!("rled {args:?}: {}", describe(&o)))
    }
}

/// The files the docs' snippets read, under their documented names (short
/// horizons: the test is about their form, not their numbers).
pub fn make_documented_files(dir: &std::path::Path) -> Result<(), String> {
    rled_in(dir, &["simulate", "paper_fig2", "--t-end", "0.5", "--no-plots"])?;
    rled_in(dir, &["sweep", "mc_robust_box50", "--arms", "16", "--t-end", "0.5", "-q", "--out", "results/mc_robust_box50.arrow"])?;
    rled_in(dir, &["report", "results/mc_robust_box50.arrow"])?;
    rled_in(
        dir,
        &["worst", "mc_robust_box50", "--budget", "64", "--t-end", "0.3", "-q", "--out", "results/mc_robust_box50_worst-e_tail_max.arrow"],
    )
}
