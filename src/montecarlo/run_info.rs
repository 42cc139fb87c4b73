//! `rled.run`: the fully resolved run behind a results file, as one typed
//! record written and read here only. With it, any row can be recomputed.

use crate::scenario::chain::{ArmFiles, ChainScenario};
use crate::scenario::{is_chain_text, DesignGrid, DesignParam, GridKind, Scenario};
use crate::sim::Precision;
use serde::{Deserialize, Serialize};

/// Metadata key holding the [`RunInfo`] as JSON (in the schema and the footer).
pub const RUN_KEY: &str = "rled.run";

/// Which command wrote a file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Command {
    /// `rled sweep` (and its shards and design sweeps).
    Sweep,
    /// `rled simulate`: one arm, recorded step by step.
    Simulate,
    /// `rled worst`: the worst-case search.
    Worst,
    /// `rled margin`: the robustness margin's search over box scales.
    Margin,
}

/// A contiguous range of arm indices, `first..end`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ArmRange {
    /// The first arm of the range.
    pub first: u64,
    /// One past the last arm of the range.
    pub end: u64,
}

impl ArmRange {
    /// Number of arms, end − first.
    pub fn len(&self) -> u64 {
        self.end - self.first
    }

    /// Whether the range holds no arm.
    pub fn is_empty(&self) -> bool {
        self.end == self.first
    }

    /// Whether `arm` lies in first..end.
    pub fn contains(&self, arm: u64) -> bool {
        (self.first..self.end).contains(&arm)
    }
}

impl std::fmt::Display for ArmRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "arms {}..{}", self.first, self.end)
    }
}

/// The design sweep a file belongs to: the varied parameters and every design.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DesignInfo {
    pub params: Vec<String>,
    pub grid: String,
    pub designs: Vec<Vec<f64>>,
}

impl DesignInfo {
    pub fn new(grid: &DesignGrid) -> DesignInfo {
        DesignInfo {
            params: grid.params.iter().map(|p| p.name().to_string()).collect(),
            grid: match grid.kind {
                GridKind::Factorial => "factorial".into(),
                GridKind::Zip => "zip".into(),
            },
            designs: grid.designs.clone(),
        }
    }

    /// The grid that ran (the scenario's `[design]` or `--design`); None
    /// when the record names a parameter this version does not know.
    pub fn grid(&self) -> Option<DesignGrid> {
        let params = self.params.iter().map(|p| DesignParam::from_name(p)).collect::<Option<Vec<_>>>()?;
        let kind = if self.grid == "zip" { GridKind::Zip } else { GridKind::Factorial };
        let consistent = self.designs.iter().all(|d| d.len() == params.len());
        consistent.then(|| DesignGrid { params, kind, designs: self.designs.clone() })
    }
}

/// The run behind a file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// The command that wrote the file.
    pub command: Command,
    /// rled's version (`CARGO_PKG_VERSION`).
    pub version: String,
    /// The scenario's name.
    pub scenario: String,
    /// The scenario file's full text: it parses to the scenario that ran.
    pub scenario_text: String,
    /// `"corrective"` or `"robust"`.
    pub controller: String,
    /// Sweeps: the arm count of the whole sweep (all shards; per design in a
    /// design sweep), its seed and sampling method, and the rows this file
    /// covers (its arms, in a plain sweep).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arms: Option<u64>,
    /// Sweeps: the seed the arms were sampled from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Sweeps: the sampling method's name (`uniform`, `loguniform`, `corners`, `lhs`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    /// Sweeps: the arm indices this file covers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm_range: Option<ArmRange>,
    /// Design sweeps: every design; rows carry their design's index.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design: Option<DesignInfo>,
    /// RK4 step size dt \[s\].
    pub dt: f64,
    /// Horizon T \[s\].
    pub t_end: f64,
    /// Start of the tail window \[s\].
    pub t_tail: f64,
    /// Divergence threshold on the state (model.md §8).
    pub divergence_limit: f64,
    /// `"f32"` or `"f64"`.
    pub precision: String,
    /// `"cpu"` or `"gpu"`.
    pub backend: String,
    /// The device that computed the run, as [`crate::Runner::adapter`] describes it.
    pub adapter: String,
    /// Single runs: every how many steps a row was saved.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub save_every: Option<u64>,
    /// n-link arms read from a URDF: its text and its motor table's, so
    /// that the scenario rebuilds from the record alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm_files: Option<ArmFiles>,
}

/// The scenario a run record holds: the paper's arm, or an n-link arm.
/// (One per command: the size of its variants does not matter.)
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum RunScenario {
    Paper(Scenario),
    Chain(ChainScenario),
}

impl RunScenario {
    /// Start of the tail window \[s\].
    pub fn t_tail(&self) -> f64 {
        match self {
            RunScenario::Paper(s) => s.t_tail(),
            RunScenario::Chain(s) => s.t_tail(),
        }
    }
}

impl RunInfo {
    /// What every file of a scenario's runs records, the rest left empty.
    pub fn new(command: Command, scenario: &Scenario, precision: Precision, backend: &str, adapter: &str) -> RunInfo {
        let horizon = [scenario.dt(), scenario.t_end(), scenario.t_tail(), scenario.divergence_limit()];
        let recorded = (scenario.name(), scenario.source_text(), scenario.kind().name(), horizon);
        Self::blank(command, recorded, precision, backend, adapter, None)
    }

    /// What every file of an n-link scenario's runs records, the rest left
    /// empty (f64 on the CPU: the only way an n-link arm runs so far).
    pub fn for_chain(command: Command, scenario: &ChainScenario, adapter: &str) -> RunInfo {
        let horizon = [scenario.dt(), scenario.t_end(), scenario.t_tail(), scenario.integration().divergence_limit];
        let recorded = (scenario.name(), scenario.source_text(), scenario.kind().name(), horizon);
        Self::blank(command, recorded, Precision::F64, "cpu", adapter, scenario.arm_files().cloned())
    }

    /// The record of a scenario given as (name, text, controller, [dt,
    /// t_end, t_tail, divergence limit]), the sweep fields left empty.
    fn blank(
        command: Command,
        (name, text, controller, [dt, t_end, t_tail, divergence_limit]): (&str, &str, &str, [f64; 4]),
        precision: Precision,
        backend: &str,
        adapter: &str,
        arm_files: Option<ArmFiles>,
    ) -> RunInfo {
        RunInfo {
            command,
            version: env!("CARGO_PKG_VERSION").to_string(),
            scenario: name.to_string(),
            scenario_text: text.to_string(),
            controller: controller.to_string(),
            arms: None,
            seed: None,
            method: None,
            arm_range: None,
            design: None,
            dt,
            t_end,
            t_tail,
            divergence_limit,
            precision: precision.name().to_string(),
            backend: backend.to_string(),
            adapter: adapter.to_string(),
            save_every: None,
            arm_files,
        }
    }

    /// The run as one line of JSON (the `rled.run` metadata value).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a RunInfo is always JSON")
    }

    /// Parses the JSON of [`Self::to_json`].
    pub fn from_json(text: &str) -> Result<RunInfo, serde_json::Error> {
        serde_json::from_str(text)
    }

    /// The scenario that ran, from its recorded text.
    pub fn scenario(&self) -> Result<Scenario, crate::scenario::ScenarioError> {
        let s = Scenario::parse(&self.scenario_text, &format!("{RUN_KEY} scenario {}", self.scenario))?;
        s.with_overrides(Some(self.dt), Some(self.t_end))
    }

    /// The scenario that ran, of either arm kind, from its recorded text
    /// (and, for a URDF arm, its recorded URDF and motor table).
    pub fn run_scenario(&self) -> Result<RunScenario, crate::scenario::ScenarioError> {
        let origin = format!("{RUN_KEY} scenario {}", self.scenario);
        if is_chain_text(&self.scenario_text) {
            let s = ChainScenario::parse_recorded(&self.scenario_text, &origin, self.arm_files.as_ref())?;
            return Ok(RunScenario::Chain(s.with_overrides(Some(self.dt), Some(self.t_end))?));
        }
        self.scenario().map(RunScenario::Paper)
    }

    /// Rows of the whole sweep: arms × designs.
    pub fn rows(&self) -> Option<u64> {
        Some(self.arms? * self.design.as_ref().map_or(1, |d| d.designs.len() as u64))
    }

    /// The fields in which two files' runs differ, apart from the arms each
    /// covers: empty when the files are parts of one run.
    pub fn differences(&self, other: &RunInfo) -> Vec<&'static str> {
        let mut out = Vec::new();
        macro_rules! compare {
            ($($field:ident),*) => {
                $(if self.$field != other.$field {
                    out.push(stringify!($field));
                })*
            };
        }
        compare!(command, version, scenario, scenario_text, controller, arms, seed, method, design, dt, t_end, t_tail);
        compare!(divergence_limit, precision, backend, save_every, arm_files);
        // Every SIMD path of the CPU reference gives the same bits
        // (tests/lanes.rs), so CPU shards from different CPUs are parts of
        // one run; GPU adapters round differently.
        if self.backend != "cpu" {
            compare!(adapter);
        }
        out
    }
}
