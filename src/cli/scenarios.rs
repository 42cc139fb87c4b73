//! Scenarios by file or by built-in name, loaded and validated once.

use super::args::Horizon;
use super::usage;
use crate::gpu::GpuError;
use crate::montecarlo::fault::LosesBatch;
use crate::scenario::Scenario;
use anyhow::Result;
use std::path::Path;

/// Built-in scenarios, compiled into the binary.
pub(super) const BUILTIN_SCENARIOS: [(&str, &str); 10] = [
    ("paper_fig1", include_str!("../../scenarios/paper_fig1.toml")),
    ("paper_fig2", include_str!("../../scenarios/paper_fig2.toml")),
    ("mc_robust_box50", include_str!("../../scenarios/mc_robust_box50.toml")),
    ("mc_corrective_box50", include_str!("../../scenarios/mc_corrective_box50.toml")),
    ("mc_design_eps", include_str!("../../scenarios/mc_design_eps.toml")),
    ("mc_fig2_drive", include_str!("../../scenarios/mc_fig2_drive.toml")),
    ("mc_fig2_drive_design", include_str!("../../scenarios/mc_fig2_drive_design.toml")),
    ("puma560_corrective", include_str!("../../scenarios/puma560_corrective.toml")),
    ("puma560_robust", include_str!("../../scenarios/puma560_robust.toml")),
    ("mc_puma560_box30", include_str!("../../scenarios/mc_puma560_box30.toml")),
];

/// A path to a scenario file, or a built-in scenario's name.
pub(super) fn load(arg: &str) -> Result<Scenario> {
    let path = Path::new(arg);
    let result = if path.exists() {
        Scenario::load(path).inspect(|s| warn_if_builtin_name(path, s.name()))
    } else if let Some((name, text)) = BUILTIN_SCENARIOS.iter().find(|(n, _)| *n == arg) {
        Scenario::parse(text, &format!("built-in scenario {name}"))
    } else {
        let names: Vec<&str> = BUILTIN_SCENARIOS.iter().map(|(n, _)| *n).collect();
        return usage(format!("{arg}: no such scenario file, and not a built-in scenario ({})", names.join(", ")));
    };
    result.map_err(|e| super::UsageError(e.to_string()).into())
}

/// A scenario file that takes a built-in scenario's `name` but is not that
/// scenario: its outputs go where the built-in's do, which a copy edited
/// without renaming does not expect, so say so.
pub(super) fn warn_if_builtin_name(path: &Path, name: &str) {
    let Some((_, builtin)) = BUILTIN_SCENARIOS.iter().find(|(n, _)| *n == name) else { return };
    if crate::storage::io::read_input(path).is_ok_and(|text| text == builtin.as_bytes()) {
        return;
    }
    super::output::error(&format!(
        "rled: warning: {} is named {name:?}, as the built-in scenario is, but is not it: its outputs go where the built-in's do (results/{name}.arrow, results/{name}/, results/{name}_worst-…); give it a name of its own",
        path.display()
    ));
}

fn check_positive(flag: &str, v: Option<f64>) -> Result<()> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => usage(format!("{flag} must be a positive number, got {x}")),
        _ => Ok(()),
    }
}

impl Horizon {
    /// Loads the scenario (file or built-in name) and applies the overrides.
    pub(super) fn load(&self, scenario: &str) -> Result<Scenario> {
        check_positive("--dt", self.dt)?;
        check_positive("--t-end", self.t_end)?;
        self.scaled(load(scenario)?)?.with_overrides(self.dt, self.t_end).map_err(|e| super::UsageError(e.to_string()).into())
    }

    /// `scenario` with `--box-scale`, if given ([`Scenario::with_box_scale`]
    /// writes the gains and integration settings as resolved, so that the
    /// overrides applied after it, and any before, are kept).
    pub(super) fn scaled(&self, scenario: Scenario) -> Result<Scenario> {
        check_positive("--box-scale", self.box_scale)?;
        match self.box_scale {
            Some(s) => scenario.with_box_scale(s).map_err(|e| super::UsageError(e.to_string()).into()),
            None => Ok(scenario),
        }
    }

    /// [`Horizon::load`] for a command that samples arms: the scenario must
    /// have a [sampling] table.
    pub(super) fn load_sweep(&self, scenario: &str) -> Result<Scenario> {
        let scenario = self.load(scenario)?;
        if scenario.sampling().is_none() {
            return usage(format!("scenario {} has no [sampling] table: a sweep needs one (see docs/scenarios.md)", scenario.name()));
        }
        Ok(scenario)
    }
}

impl super::args::GpuOptions {
    /// The adapter asked for: by name, by index, or inside a Slurm job with
    /// GPUs the one Slurm gave this task; else the best.
    pub(super) fn selection(&self) -> crate::gpu::AdapterSelection {
        use crate::gpu::AdapterSelection;
        if let Some(name) = &self.adapter {
            return AdapterSelection::Named(name.clone());
        }
        if let Some(i) = self.adapter_index {
            return AdapterSelection::Index(i);
        }
        if std::env::var_os("SLURM_STEP_GPUS").is_some() || std::env::var_os("SLURM_JOB_GPUS").is_some() {
            let hardware: Vec<usize> =
                crate::gpu::list_adapters().iter().enumerate().filter(|(_, a)| a.device_type != "Cpu").map(|(i, _)| i).collect();
            if let Some(i) = crate::gpu::slurm_adapter_index(|k| std::env::var(k).ok(), &hardware) {
                return AdapterSelection::Index(i);
            }
        }
        AdapterSelection::Best
    }

    pub(super) fn checked(self) -> Result<Self> {
        let max = crate::gpu::MAX_STEPS_PER_DISPATCH;
        if self.steps_per_dispatch == 0 || self.steps_per_dispatch > max {
            return usage(format!(
                "--steps-per-dispatch must be between 1 and {max} (the step tables of one submission take 64 KiB per 185 steps in f64), got {}",
                self.steps_per_dispatch
            ));
        }
        Ok(self)
    }
}

impl super::args::BackendOptions {
    /// Refuses `--adapter`/`--adapter-index` with `--backend cpu`, where
    /// they would be ignored silently.
    pub(super) fn check_adapter(&self) -> Result<()> {
        if matches!(self.backend, super::args::BackendArg::Cpu) && (self.gpu.adapter.is_some() || self.gpu.adapter_index.is_some()) {
            let flag = if self.gpu.adapter.is_some() { "--adapter" } else { "--adapter-index" };
            return super::usage(format!(
                "{flag} picks a GPU adapter, and --backend cpu uses none: drop {flag}, or use --backend gpu (or auto)"
            ));
        }
        Ok(())
    }

    /// Opens the backend for `scenario`, on `pool`'s threads, lost at the
    /// batch `RLED_FAULT` names, if any (a test hook: [`LosesBatch`]). A
    /// scenario with a drive (in its `[drive]` or a design's) runs on the
    /// CPU: `--backend gpu` is refused, `auto` takes the CPU.
    pub(super) fn open(
        &self,
        pool: &rayon::ThreadPool,
        scenario: &crate::scenario::Scenario,
    ) -> Result<LosesBatch<crate::backend::Runner>> {
        let driven = scenario.designs().iter().any(|d| d.drive().is_some());
        if driven {
            match self.backend {
                super::args::BackendArg::Gpu => {
                    return super::usage(format!(
                        "scenario {} has a drive ([drive] or a drive design axis): the drive runs on the CPU only so far (docs/drive.md); use --backend cpu",
                        scenario.name()
                    ));
                }
                super::args::BackendArg::Auto => {
                    self.check_adapter()?;
                    super::output::error(&format!(
                        "rled: --backend auto: scenario {} has a drive, which runs on the CPU only so far: using the CPU",
                        scenario.name()
                    ));
                    let precision = self.precision.map(Into::into).unwrap_or(crate::sim::Precision::F64);
                    let runner = crate::backend::Runner::Cpu(crate::montecarlo::sweep::CpuRunner::new(precision));
                    return Ok(LosesBatch::from_env(runner, |l| GpuError::Batch {
                        batch: l.batch,
                        first: l.first,
                        end: l.end,
                        reason: "the backend was lost (injected by RLED_FAULT)".into(),
                    }));
                }
                super::args::BackendArg::Cpu => {}
            }
        }
        self.check_adapter()?;
        let gpu = self.gpu.clone().checked()?;
        let precision = self.precision.map(Into::into);
        let adapter = gpu.selection();
        let runner = pool
            .install(|| crate::backend::Runner::open(self.backend.into(), &adapter, precision, gpu.steps_per_dispatch))
            .map_err(super::NoAdapterError::or_usage)?;
        Ok(LosesBatch::from_env(runner, |l| GpuError::Batch {
            batch: l.batch,
            first: l.first,
            end: l.end,
            reason: "the backend was lost (injected by RLED_FAULT)".into(),
        }))
    }
}
