//! rled inside another program — the Python module in `python/` — as the
//! command line: a command run from its arguments exactly as `rled ARGS…`
//! runs it (the same parsing, defaults, validation and files), but with
//! what it would print kept for the caller, its progress counted where the
//! caller can read it, a way to stop it, and its failures returned rather
//! than printed.
//!
//! One command runs at a time in a process: [`run`] waits for the one
//! before it. What it would print goes to the [`Session`] the caller
//! passed, and so does the progress counter of a sweep or a search; the
//! caller reads both from another thread while the command runs.
//! [`Session::cancel`] stops the command within milliseconds
//! (`crate::sim::cancel`): temporary files are removed, a
//! checkpoint stays for `--resume`, and [`run`] returns
//! [`Failure::Cancelled`].

use super::args::Cli;
pub use super::host::Session;
use super::host::{keep_stdout, set_active};
use super::UsageError;
use crate::sim::cancel::Cancelled;
use clap::Parser;
use std::sync::{Arc, Mutex};

/// Held while a command runs: one at a time.
static RUNNING: Mutex<()> = Mutex::new(());

/// How a command ended that did not succeed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Failure {
    /// Bad input — flags, scenario, input files — that the command line
    /// refuses with exit status 2: the message, causes included.
    Usage(String),
    /// A run that failed (exit status 1 on the command line): the message,
    /// causes included.
    Run(String),
    /// No GPU adapter matches what the run asks for (exit status 2 on the
    /// command line): what was found, and how to get one.
    Unavailable(String),
    /// Stopped by [`Session::cancel`]: what was cleaned up and what was
    /// kept, as a sentence.
    Cancelled(String),
    /// A bug in rled (a panic), with its message.
    Panic(String),
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::Usage(m) | Failure::Run(m) | Failure::Unavailable(m) | Failure::Cancelled(m) => f.write_str(m),
            Failure::Panic(m) => write!(f, "rled panicked (a bug; please report it): {m}"),
        }
    }
}

/// Runs `rled ARGS…` (`args` without the program's name) in this process,
/// for `session`. Ok gives the command line's exit status: 0, or a status
/// of a command that wrote its outputs and still did not succeed (3, a
/// sweep whose dt/2 check failed; 1, a theorem or validation that failed),
/// whose reasons are in the session's messages. `--help` is Ok(0), its
/// text in the session's standard output.
pub fn run(args: &[String], session: &Arc<Session>) -> Result<u8, Failure> {
    let _one_at_a_time = RUNNING.lock().unwrap_or_else(|e| e.into_inner());
    set_active(Some(session));
    let argv = std::iter::once("rled".to_string()).chain(args.iter().cloned());
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match Cli::try_parse_from(argv) {
        Ok(cli) => super::dispatch(cli),
        Err(e) if e.use_stderr() => Err(UsageError(e.render().to_string().trim_end().to_string()).into()),
        Err(e) => {
            keep_stdout(&e.render().to_string());
            Ok(std::process::ExitCode::SUCCESS)
        }
    }));
    set_active(None);
    let stopped = session.is_cancelled();
    match outcome {
        Ok(Ok(code)) => Ok(status(code)),
        Ok(Err(err)) => {
            let mut message = err.to_string();
            for cause in err.chain().skip(1) {
                message.push_str(&format!("\n  caused by: {cause}"));
            }
            if stopped {
                Err(Failure::Cancelled(stopped_message()))
            } else if err.downcast_ref::<super::NoAdapterError>().is_some() {
                Err(Failure::Unavailable(message))
            } else if super::is_bad_input(&err) {
                Err(Failure::Usage(message))
            } else {
                Err(Failure::Run(message))
            }
        }
        Err(payload) if payload.is::<Cancelled>() => Err(Failure::Cancelled(stopped_message())),
        Err(payload) => {
            let text = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "(no message)".into());
            Err(Failure::Panic(text))
        }
    }
}

/// The number an [`std::process::ExitCode`] carries (it has no getter):
/// the command line's statuses are 0 to 3, and 128 + N.
fn status(code: std::process::ExitCode) -> u8 {
    (0..=u8::MAX).find(|&n| std::process::ExitCode::from(n) == code).unwrap_or(1)
}

/// What a stopped command left: the writers removed their temporary files
/// as the stop unwound them, and a checkpoint stays where it was, for
/// `--resume`.
fn stopped_message() -> String {
    "stopped: temporary files removed; a sweep's checkpoint, if it had one, is kept for resume".to_string()
}

/// A scenario as the command line reads it.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioText {
    /// Its `name`.
    pub name: String,
    /// Its TOML text.
    pub text: String,
    /// The file it was read from (None: a built-in, or one written by
    /// [`scenario_with`]).
    pub path: Option<std::path::PathBuf>,
    /// The folder its relative `arm.urdf` and `arm.motors` start from.
    pub folder: Option<std::path::PathBuf>,
    /// Whether it is a built-in scenario, unchanged.
    pub builtin: bool,
}

/// The scenario `source` names — a file, or a built-in scenario's name — as
/// `rled sweep SOURCE` reads and validates it.
pub fn load_scenario(source: &str) -> Result<ScenarioText, Failure> {
    let path = std::path::Path::new(source);
    let usage = |e: anyhow::Error| Failure::Usage(e.to_string());
    let name = match super::chain::chain_scenario(source, &super::args::Horizon::default()).map_err(usage)? {
        Some(s) => s.name().to_string(),
        None => super::scenarios::load(source).map_err(usage)?.name().to_string(),
    };
    if path.exists() {
        let text = crate::storage::io::read_input(path).map_err(|e| Failure::Usage(e.to_string()))?;
        let text = String::from_utf8(text).map_err(|_| Failure::Usage(format!("{source}: not UTF-8 text")))?;
        let folder = std::path::absolute(path).ok().and_then(|p| p.parent().map(|p| p.to_path_buf()));
        Ok(ScenarioText { name, text, path: std::path::absolute(path).ok(), folder, builtin: false })
    } else {
        let (_, text) = super::scenarios::BUILTIN_SCENARIOS.iter().find(|(n, _)| *n == source).expect("a built-in: it loaded");
        Ok(ScenarioText { name, text: text.to_string(), path: None, folder: None, builtin: true })
    }
}

/// A scenario from its TOML text, whose relative `arm.urdf` and
/// `arm.motors` start from `folder` (made absolute), validated as a file
/// is.
pub fn scenario_from_text(text: &str, folder: &std::path::Path) -> Result<ScenarioText, Failure> {
    let doc: toml::Table = text.parse().map_err(|e| Failure::Usage(format!("scenario text: does not parse: {e}")))?;
    let name = match doc.get("name") {
        Some(toml::Value::String(n)) => n.clone(),
        _ => return Err(Failure::Usage("scenario text: name: a scenario needs a `name` (a string)".into())),
    };
    let folder = std::path::absolute(folder).map_err(|e| Failure::Usage(format!("{}: {e}", folder.display())))?;
    scenario_with(&ScenarioText { name, text: text.to_string(), path: None, folder: Some(folder), builtin: false }, &[])
}

/// `base` with keys set: each override names a key by its dotted path
/// (`controller.robust.eps_e`), by its own name where one key has it
/// (`dt`), or by a design axis of a two-link scenario (`eps_e`, `zeta_e0`,
/// `v_max`: set as `--design` sets them, checked as it checks them);
/// `box_scale` scales the box of a two-link scenario as `--box-scale`
/// does. The copy's `name` gets the overrides (`mc_robust_box50-eps_e=5.0`),
/// unless `name` is one of them, so that its outputs never collide with
/// the original's. A relative `arm.urdf` or `arm.motors` is made absolute,
/// since the text no longer lives beside them. Validated as a file is; an
/// unknown key or a bad value is a [`Failure::Usage`] naming it.
pub fn scenario_with(base: &ScenarioText, overrides: &[(String, toml::Value)]) -> Result<ScenarioText, Failure> {
    use crate::scenario::keys::KEYS;
    use crate::scenario::{is_chain_text, DesignParam, Scenario, ScenarioError};
    let label = format!("scenario {} with overrides", base.name);
    let bad = |key: &str, reason: String| Failure::Usage(format!("{label}: {key}: {reason}"));
    let usage = |e: ScenarioError| Failure::Usage(e.to_string());
    let number = |key: &str, v: &toml::Value| {
        v.as_float().or_else(|| v.as_integer().map(|i| i as f64)).ok_or_else(|| bad(key, format!("must be a number, got {v}")))
    };
    let chain = is_chain_text(&base.text);
    let mut doc: toml::Table = base.text.parse().map_err(|e| bad("(text)", format!("does not parse: {e}")))?;
    let (mut suffix, mut name, mut box_scale, mut axes) = (String::new(), None, None, Vec::new());
    for (key, value) in overrides {
        if key == "box_scale" {
            box_scale = Some(number(key, value)?);
            continue;
        }
        if !chain && DesignParam::from_name(key).is_some_and(|p| !p.sets_box()) {
            axes.push((key.clone(), number(key, value)?));
            suffix.push_str(&format!("-{key}={value}"));
            continue;
        }
        let path = if key.contains('.') {
            key.clone()
        } else {
            let matches: Vec<String> = KEYS.iter().filter(|k| k.name == key).flat_map(|k| k.tables.iter().map(|t| k.path_in(t))).collect();
            match &matches[..] {
                [one] => one.clone(),
                [] => {
                    return Err(bad(
                        key,
                        "no such scenario key (docs/scenarios.md lists them; a dotted path such as integration.dt names one exactly)"
                            .into(),
                    ))
                }
                many => return Err(bad(key, format!("is ambiguous: name one of {} by its dotted path", many.join(", ")))),
            }
        };
        if path == "name" {
            name = Some(value.as_str().ok_or_else(|| bad(key, "must be a string".into()))?.to_string());
            continue;
        }
        set_dotted(&mut doc, &path, value.clone()).map_err(|reason| bad(&path, reason))?;
        suffix.push_str(&format!("-{key}={value}"));
    }
    // A key set to one value is no longer a design axis: it leaves the
    // `[design]` grid (the whole table, once no axis is left in it).
    let fixed: Vec<&str> = overrides
        .iter()
        .flat_map(|(key, _)| {
            KEYS.iter().flat_map(move |k| {
                // By one of its axes, that axis; by the key itself, all of them.
                let whole = k.name == key || k.tables.iter().any(|t| k.path_in(t) == *key);
                k.design.iter().filter(move |a| whole || a.name == key).map(|a| a.name)
            })
        })
        .collect();
    if let Some(toml::Value::Table(grid)) = doc.get_mut("design") {
        grid.retain(|axis, _| !fixed.contains(&axis));
        if grid.keys().all(|k| k == "grid") {
            doc.remove("design");
        }
    }
    if let Some(folder) = &base.folder {
        if let Some(toml::Value::Table(arm)) = doc.get_mut("arm") {
            for file in ["urdf", "motors"] {
                if let Some(toml::Value::String(p)) = arm.get_mut(file) {
                    if std::path::Path::new(p.as_str()).is_relative() {
                        *p = folder.join(&*p).display().to_string();
                    }
                }
            }
        }
    }
    let renamed = name.is_some();
    let name = name.unwrap_or_else(|| format!("{}{}", base.name, suffix.replace(['"', '/', ' '], "")));
    doc.insert("name".into(), name.clone().into());
    let header = if overrides.is_empty() {
        String::new()
    } else {
        format!("# {} with {}\n", base.name, overrides.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(", "))
    };
    let text = format!("{header}{}", toml::to_string(&doc).map_err(|e| bad("(text)", e.to_string()))?);
    if chain {
        if box_scale.is_some() {
            return Err(bad(
                "box_scale",
                "an n-link arm's box is scaled in its file so far ([arm.box] and [sampling.box] scale = [lo, hi])".into(),
            ));
        }
        let s = crate::scenario::chain::ChainScenario::parse(&text, &label, base.folder.as_deref()).map_err(usage)?;
        return Ok(ScenarioText { name: s.name().to_string(), text, path: None, folder: base.folder.clone(), builtin: false });
    }
    let mut s = Scenario::parse(&text, &label).map_err(usage)?;
    if !axes.is_empty() {
        s = s.with_axis_values(&axes, &name, &header).map_err(usage)?;
    }
    if let Some(scale) = box_scale {
        s = s.with_box_scale(scale).map_err(usage)?;
        if renamed {
            // `--box-scale` names its copy; the caller's name stands.
            let mut doc: toml::Table = s.source_text().parse().map_err(|e| bad("(text)", format!("does not parse: {e}")))?;
            doc.insert("name".into(), name.clone().into());
            let text = format!("{header}{}", toml::to_string(&doc).map_err(|e| bad("(text)", e.to_string()))?);
            s = Scenario::parse(&text, &label).map_err(usage)?;
        }
    }
    Ok(ScenarioText {
        name: s.name().to_string(),
        text: s.source_text().to_string(),
        path: None,
        folder: base.folder.clone(),
        builtin: false,
    })
}

/// Sets `doc[a][b]…[last] = value`, creating the tables on the way.
fn set_dotted(doc: &mut toml::Table, path: &str, value: toml::Value) -> Result<(), String> {
    let mut parts: Vec<&str> = path.split('.').collect();
    let last = parts.pop().ok_or("an empty key")?;
    let mut table = doc;
    for part in parts {
        let entry = table.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        table = entry.as_table_mut().ok_or_else(|| format!("{part} is not a table in the scenario"))?;
    }
    table.insert(last.to_string(), value);
    Ok(())
}

/// Every batch of an Arrow IPC file rled wrote, each checksum checked
/// (`rled verify`'s reading), with the file's metadata in the schema: the
/// schema's own, and the footer's where both have a key.
pub fn read_arrow(path: &std::path::Path) -> Result<(arrow_schema::SchemaRef, Vec<arrow_array::RecordBatch>), Failure> {
    let (schema, batches, metadata) = crate::storage::io::read_arrow_file(path).map_err(|e| Failure::Usage(e.to_string()))?;
    let schema = Arc::new(schema.as_ref().clone().with_metadata(metadata));
    let batches = batches
        .into_iter()
        .map(|b| b.with_schema(schema.clone()))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| Failure::Usage(format!("{}: {e}", path.display())))?;
    Ok((schema, batches))
}

/// Writes `batches` as an Arrow IPC file rled reads (checksums in every
/// message), atomically; refuses an existing file unless `force`.
pub fn write_arrow(
    path: &std::path::Path,
    schema: arrow_schema::SchemaRef,
    batches: &[arrow_array::RecordBatch],
    force: bool,
) -> Result<(), Failure> {
    let fail = |e: crate::storage::io::IoError| Failure::Usage(e.to_string());
    let mut w = crate::storage::io::ArrowFileWriter::create(path, schema, force).map_err(fail)?;
    for b in batches {
        w.write(b).map_err(fail)?;
    }
    w.finish().map_err(fail)?;
    Ok(())
}

/// The CPU's SIMD paths and the GPU adapters `rled adapters` lists, as JSON:
/// `{"cpu": {"current", "available"}, "adapters": [{name, backend,
/// device_type, driver, shader_f64, max_joints_f32, max_joints_f64}]}`.
pub fn adapters_json() -> String {
    use crate::numeric::SimdPath;
    let adapters: Vec<serde_json::Value> = crate::gpu::list_adapters()
        .iter()
        .map(|a| {
            serde_json::json!({
                "name": a.name,
                "backend": a.backend,
                "device_type": a.device_type,
                "driver": a.driver,
                "driver_info": a.driver_info,
                "shader_f64": a.shader_f64,
                "max_joints_f32": crate::gpu::chain::max_joints(a, crate::sim::Precision::F32),
                "max_joints_f64": if a.shader_f64 { Some(crate::gpu::chain::max_joints(a, crate::sim::Precision::F64)) } else { None },
            })
        })
        .collect();
    serde_json::json!({
        "cpu": {
            "current": SimdPath::current().name(),
            "available": SimdPath::available().iter().map(|p| p.name()).collect::<Vec<_>>(),
        },
        "adapters": adapters,
    })
    .to_string()
}
