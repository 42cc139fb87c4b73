//! The command line as clap parses it; the doc comments are the help text.
//! Raw flags become validated settings in each command's module, once.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// rled — how robust is a tracking controller for a rigid-link
/// electrically-driven robot arm over its whole uncertainty box?
#[derive(Parser, Debug)]
#[command(name = "rled", version, about, long_about = None)]
pub(super) struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub(super) enum Command {
    /// Simulate a scenario's single arm; write trajectory.arrow, plots and a summary.
    Simulate(SimulateArgs),
    /// Monte Carlo sweep: sampled arms, one row of statistics per arm in an Arrow file.
    Sweep(SweepArgs),
    /// Merge the files of one sweep (shards, or merges of shards) into one file.
    Merge(MergeArgs),
    /// Summarize a sweep results file against the theory: report.md, report.html and the plots, in <stem>_report/ beside the file.
    Report(ReportArgs),
    /// Compare sweep results files: quantiles of every statistic side by side and their differences to the first file; where runs share arms (same seed, method and arm count), per-arm paired differences with a sign test. Writes report.md and report.html in <first stem>_compare/ beside the first file.
    Compare(CompareArgs),
    /// Check files rled wrote (results, merges, checkpoints, trajectories): checksums, rows, sampled inputs.
    Verify(VerifyArgs),
    /// List the GPU adapters wgpu finds: name, backend, type, driver, f64 support, limits.
    Adapters,
    /// Run the same arms on CPU f64, CPU f32, GPU f32 and GPU f64 and compare every statistic.
    Validate(ValidateArgs),
    /// Measure arm-steps per second of every backend, the machine's FMA peak and memory; print Markdown.
    Bench(BenchArgs),
    /// Search the sampled ranges for the worst arm (CMA-ES), next to Monte Carlo at the same budget.
    Worst(WorstArgs),
    /// The robustness margin: the largest box scale at which every arm meets a spec (bisection on the scale, Monte Carlo and CMA-ES at each), with a witness arm and the theory's own crossing.
    Margin(MarginArgs),
    /// Show what rled reads of an arm (URDF + motors, or a built-in): joints, links, motors, M, C, G, F and the RNEA torque at a state, and the theory's bounds.
    Arm(ArmArgs),
    /// Write (and with --submit, submit) a Slurm job array that runs a sweep in shards, and the job that merges and reports it.
    Slurm(SlurmArgs),
}

/// Floating-point precision of the arithmetic.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PrecisionArg {
    F64,
    F32,
}

impl From<PrecisionArg> for crate::sim::Precision {
    fn from(p: PrecisionArg) -> Self {
        match p {
            PrecisionArg::F64 => crate::sim::Precision::F64,
            PrecisionArg::F32 => crate::sim::Precision::F32,
        }
    }
}

/// Where the arms run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BackendArg {
    /// The CPU reference (rayon threads, on the widest SIMD lanes the CPU has: AVX-512, AVX2 or NEON; RLED_SIMD=scalar|avx2|avx512|neon forces one).
    Cpu,
    /// The WGSL kernel on a GPU adapter (see `rled adapters`).
    Gpu,
    /// A hardware GPU if one is found, else the CPU.
    Auto,
}

impl From<BackendArg> for crate::backend::BackendChoice {
    fn from(b: BackendArg) -> Self {
        match b {
            BackendArg::Cpu => crate::backend::BackendChoice::Cpu,
            BackendArg::Gpu => crate::backend::BackendChoice::Gpu,
            BackendArg::Auto => crate::backend::BackendChoice::Auto,
        }
    }
}

#[derive(Args, Debug)]
pub(super) struct ArmArgs {
    /// A URDF file (its motor table beside it as NAME.motors.toml, or --motors), or a built-in arm: paper_2link, puma560, puma560_3axis.
    pub arm: String,
    /// The motor table (TOML, one [[motor]] per joint: docs/arms.md).
    #[arg(long)]
    pub motors: Option<PathBuf>,
    /// Joint positions [rad], comma-separated, one per joint [default: zeros].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub q: Option<Vec<f64>>,
    /// Joint velocities [rad/s] [default: zeros].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub qd: Option<Vec<f64>>,
    /// Joint accelerations [rad/s²] [default: zeros].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub qdd: Option<Vec<f64>>,
    /// Also bound over a box: every mass, COM, inertia, joint-origin length and rotor inertia scaled by LO..HI (e.g. 0.7,1.3).
    #[arg(long, value_delimiter = ',')]
    pub box_scale: Option<Vec<f64>>,
    /// Print one JSON object (keys M, C, G, F, tau, gravity, m1, m2, c_bar, g_bar, joints: docs/arms.md).
    #[arg(long, conflicts_with = "urdf")]
    pub json: bool,
    /// Print the arm as rled read it, as URDF: one link per moving joint, fixed joints merged, visuals dropped.
    #[arg(long)]
    pub urdf: bool,
}

#[derive(Args, Debug)]
pub(super) struct BenchArgs {
    /// Largest arm count measured (of 10^2, 10^3, …: 10^6 and 10^7 fill a large GPU).
    #[arg(long, default_value_t = 100_000)]
    pub max_arms: u64,
    /// RK4 steps per measured run (the per-arm setup, about 6 µs per arm
    /// and thread, is then 4% of a run, as it is under 0.1% of a real 10 s
    /// sweep; at 200 steps it would be a third).
    #[arg(long, default_value_t = 2000)]
    pub steps: u64,
    /// Runs per measurement (the median is reported, with min and max).
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Skip the GPU backends.
    #[arg(long, conflicts_with = "gpu_only")]
    pub no_gpu: bool,
    /// Measure the GPU backends only (no memory, CPU, thread-scaling or peak sections).
    #[arg(long)]
    pub gpu_only: bool,
    /// Skip the peak-memory measurement of a 10^6-arm sweep.
    #[arg(long)]
    pub no_memory: bool,
    /// Measure the n-link arms only (the 3- and 6-axis Puma, robust: CPU f64, and the n-link kernel in f32 and
    /// f64 unless --no-gpu), beside the paper arm's robust sweep.
    #[arg(long, conflicts_with = "gpu_only")]
    pub n_link_only: bool,
    /// Measure batched forward dynamics only: q̈ of the 6-axis Puma at STATES random states (ABA, and CRBA with
    /// LDLᵀ), CPU f64 lanes, one thread and every thread; scripts/pinocchio_peer.py runs Pinocchio's
    /// abaInParallel beside it.
    #[arg(long, value_name = "STATES", conflicts_with_all = ["gpu_only", "n_link_only"])]
    pub forward_dynamics: Option<usize>,
    /// GPU adapter name substring.
    #[arg(long, value_name = "SUBSTRING")]
    pub adapter: Option<String>,
}

/// Overrides of the scenario's box and integration settings, shared by the commands.
#[derive(Args, Debug, Clone, Copy, Default)]
pub(super) struct Horizon {
    /// Scale the box by S about the nominal arm: every sampled parameter range and the design box
    /// (±50% becomes ±50·S%; disturbance and initial-error ranges stay). The scenario gets the name
    /// <name>-box<S>, so its outputs never collide with the scenario's own.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub box_scale: Option<f64>,
    /// Override the horizon T [s].
    #[arg(long)]
    pub t_end: Option<f64>,
    /// Override the integration step dt [s].
    #[arg(long)]
    pub dt: Option<f64>,
}

/// How the GPU backend is chosen and driven, shared by sweep and validate.
#[derive(Args, Debug, Clone)]
pub(super) struct GpuOptions {
    /// Pick the GPU adapter whose name contains this (case-insensitive); see `rled adapters`.
    #[arg(long, value_name = "SUBSTRING", conflicts_with = "adapter_index")]
    pub adapter: Option<String>,
    /// Pick the GPU adapter by its index in `rled adapters` [default: inside a Slurm job, the
    /// GPU Slurm gave the task (docs/cluster.md); else the best adapter].
    #[arg(long, value_name = "I")]
    pub adapter_index: Option<usize>,
    /// RK4 steps per GPU submission, which the host waits for (bounds how long the GPU runs
    /// unchecked; at most 32768). Each is split into dispatches of at most 371 steps in f32 and
    /// 185 in f64, the step table's 64 KiB uniform window.
    #[arg(long, default_value_t = 2000)]
    pub steps_per_dispatch: u32,
}

/// `--design`'s help, with the names it takes from the table of design
/// parameters.
fn design_help() -> String {
    let names: Vec<&str> = crate::scenario::DesignParam::ALL.iter().map(|p| p.name()).collect();
    format!(
        "A design sweep: run the arms under every design of these values, e.g. `--design eps_l=0.1,1,10` (repeatable; replaces the scenario's [design]). NAME is one of: {}, or the box's box_scale (as --box-scale) and range.<parameter> (that parameter's sampled range and design-box range nominal × [1 − w, 1 + w], e.g. range.L1=0.1,0.25)",
        names.join(", ")
    )
}

/// The design grid, the dt/2 check and the batching of a sweep, shared by
/// sweep and slurm (which passes them to each task's sweep).
#[derive(Args, Debug, Clone)]
pub(super) struct RowOptions {
    #[arg(long, value_name = "NAME=V1,V2,…", help = design_help())]
    pub design: Vec<String>,
    /// Combine the --design lists as a zip of equal-length lists instead of a full factorial.
    #[arg(long)]
    pub design_zip: bool,
    /// Rerun K arms (spread over the sweep, or over each shard) at dt/2 and report the change; 0 turns it off.
    #[arg(long, value_name = "K", default_value_t = 8)]
    pub check_dt: u64,
    /// Exit 0 even when the dt/2 check finds the run unconverged (a warning still says so); without it the sweep writes its file and exits 3.
    #[arg(long)]
    pub allow_unconverged: bool,
    /// Arms held in memory and written per batch [default: 4096 on the CPU, up to 262144 on the GPU; an n-link arm's about 2e7 arm-steps, 50 arms of mc_puma560_box30].
    #[arg(long)]
    pub batch_size: Option<usize>,
}

/// What to do with the outputs and checkpoint of an earlier run of the same
/// command, shared by sweep and worst.
#[derive(Args, Debug, Clone, Copy)]
pub(super) struct Rerun {
    /// Replace existing output files, and start over where an earlier run left a checkpoint.
    #[arg(long)]
    pub force: bool,
    /// Continue an interrupted run of this same command from the batches its checkpoint holds
    /// (a worst-case search replays them, and comes back to where it stopped).
    #[arg(long, conflicts_with = "force")]
    pub resume: bool,
}

/// Where and in which precision the arms run, shared by sweep and worst.
#[derive(Args, Debug, Clone)]
pub(super) struct BackendOptions {
    /// Floating-point precision [default: f64 on the CPU, f32 on the GPU].
    #[arg(long, value_enum)]
    pub precision: Option<PrecisionArg>,
    /// Where the arms run.
    #[arg(long, value_enum, default_value = "cpu")]
    pub backend: BackendArg,
    #[command(flatten)]
    pub gpu: GpuOptions,
}

#[derive(Args, Debug)]
pub(super) struct ValidateArgs {
    /// Scenario file with a [sampling] table, or a built-in name.
    #[arg(default_value = "mc_robust_box50")]
    pub scenario: String,
    /// Number of arms (the first N of the sweep).
    #[arg(long, default_value_t = 64)]
    pub arms: u64,
    /// Seed [default: the scenario's].
    #[arg(long)]
    pub seed: Option<u64>,
    #[command(flatten)]
    pub horizon: Horizon,
    #[command(flatten)]
    pub gpu: GpuOptions,
}

#[derive(Args, Debug)]
pub(super) struct SweepArgs {
    /// Scenario file with a [sampling] table, or a built-in name.
    #[arg(default_value = "mc_robust_box50")]
    pub scenario: String,
    /// Number of arms [default: the scenario's; for `corners`, every vertex].
    #[arg(long)]
    pub arms: Option<u64>,
    /// Seed of the counter-based generator [default: the scenario's].
    #[arg(long)]
    pub seed: Option<u64>,
    #[command(flatten)]
    pub horizon: Horizon,
    /// Worker threads [default: all cores; at most 8 per core].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Compute only shard K of N (0 ≤ K < N): a contiguous block of arm indices. `slurm` takes
    /// K/N from the job array (SLURM_ARRAY_TASK_ID, _MIN, _MAX or _COUNT, _STEP); `slurm/N`
    /// takes K = SLURM_ARRAY_TASK_ID of N shards, so that a task resubmitted alone keeps its
    /// shard. With either, the output name gets the shard: big.arrow → big.shard-0007-of-0032.arrow.
    #[arg(long, value_name = "K/N|slurm|slurm/N")]
    pub shard: Option<String>,
    /// Output file [default: results/<scenario name>.arrow, with the overrides in the name].
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub rerun: Rerun,
    #[command(flatten)]
    pub run: BackendOptions,
    #[command(flatten)]
    pub rows: RowOptions,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Args, Debug)]
pub(super) struct MergeArgs {
    /// Output file (it must not exist, unless --force).
    pub out: PathBuf,
    /// The files of one sweep: shards, or merges of shards.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Merge even when arms are missing (incomplete shards, absent shards); the output records which.
    #[arg(long)]
    pub allow_incomplete: bool,
    /// Replace an existing output file.
    #[arg(long)]
    pub force: bool,
}

#[derive(Args, Debug)]
pub(super) struct VerifyArgs {
    /// The files to check.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
}

#[derive(Args, Debug)]
pub(super) struct ReportArgs {
    /// A sweep results file.
    pub file: PathBuf,
    /// Do not draw the PNG plots.
    #[arg(long)]
    pub no_plots: bool,
    /// A per-arm target the designs are held to, `COLUMN<=V` or `COLUMN>=V` on a statistic (e.g. 'e_tail_max<=2e-3'): the fraction of arms meeting it per design, and for a design sweep of the drive the smallest sample_hz and v_max at which every arm does.
    #[arg(long)]
    pub target: Option<String>,
    /// Output folder for report.md, report.html and the plots [default: <stem>_report beside the file].
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub(super) struct CompareArgs {
    /// Two or more sweep results files; the first is the baseline the others are compared with.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Output folder for report.md and report.html [default: <first file's stem>_compare beside the first file].
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub(super) struct SimulateArgs {
    /// Scenario files, or names of built-in scenarios (paper_fig1, paper_fig2, ...). With
    /// several, each runs into <out>/<its name> and their errors are drawn on common axes
    /// in <out>/compare_errors.png (--out default: results).
    #[arg(default_value = "paper_fig2", conflicts_with = "from", num_args = 1..)]
    pub scenario: Vec<String>,
    /// Rerun one arm of a sweep's results file (with --arm): its scenario, seed, arm count, design
    /// grid, step and horizon are the file's own.
    #[arg(long, value_name = "RESULTS", requires = "arm")]
    pub from: Option<PathBuf>,
    /// The arm of --from to rerun (its `arm` column).
    #[arg(long, value_name = "I", requires = "from")]
    pub arm: Option<u64>,
    /// The design of --from's arm, in a design sweep (its `design` column) [default: 0].
    #[arg(long, value_name = "D", requires = "from")]
    pub design: Option<u64>,
    /// Output directory [default: results/<scenario name>, or results/<scenario>_arm<I> with --from].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Save every K-th step [default: so that the run has about 4000 rows].
    #[arg(long, value_name = "K")]
    pub save_every: Option<u64>,
    #[command(flatten)]
    pub horizon: Horizon,
    /// Do not draw the PNG plots.
    #[arg(long)]
    pub no_plots: bool,
}

#[derive(Args, Debug)]
pub(super) struct WorstArgs {
    /// Scenario file with a [sampling] table, or a built-in name.
    #[arg(default_value = "mc_robust_box50")]
    pub scenario: String,
    /// Arms the search simulates; plain Monte Carlo simulates as many, for comparison.
    #[arg(long, default_value_t = 4096)]
    pub budget: u64,
    /// The statistic to maximize: a statistics or theory column of the results (e_tail_max, e_ratio, uE_abs_max, ...).
    #[arg(long, default_value = crate::montecarlo::worst::DEFAULT_OBJECTIVE)]
    pub objective: String,
    /// Seed of the Monte Carlo arms and of the search [default: the scenario's].
    #[arg(long)]
    pub seed: Option<u64>,
    /// The search's first population [default: 4 + 3 ln(dimensions), rounded up to the CPU's lanes].
    #[arg(long)]
    pub population: Option<usize>,
    #[command(flatten)]
    pub horizon: Horizon,
    /// Worker threads [default: all cores; at most 8 per core].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output file [default: results/<scenario name>_worst-<objective>.arrow]; the worst arm's
    /// scenario goes beside it (.toml), the report into <stem>_report/.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub rerun: Rerun,
    #[command(flatten)]
    pub run: BackendOptions,
    /// Do not draw the PNG plot.
    #[arg(long)]
    pub no_plots: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Args, Debug)]
pub(super) struct MarginArgs {
    /// Scenario file with a [sampling] table, or a built-in name (the paper's two-link arm).
    #[arg(default_value = "mc_robust_box50")]
    pub scenario: String,
    /// A per-arm condition, repeatable (every one must hold): COLUMN<=VALUE or COLUMN>=VALUE on a statistics,
    /// theory or sampled-input column (e_tail_max<=1e-3, uE_abs_max<=48, p_m1>=0.3), or `theorem` (the
    /// hypothesis window (47) holds from some t_hyp to the end, and within it the theorem's bounds on V and ‖r‖).
    #[arg(long, required = true, value_name = "CONDITION")]
    pub spec: Vec<String>,
    /// Arms per box scale of Monte Carlo, and as many of the CMA-ES search.
    #[arg(long, default_value_t = 1024)]
    pub budget: u64,
    /// Close the bracket [lower, upper] when upper − lower ≤ TOLERANCE × upper.
    #[arg(long, default_value_t = 0.05)]
    pub tolerance: f64,
    /// The largest box scale tried (and at most where a parameter's lower bound reaches 0).
    #[arg(long, default_value_t = 4.0)]
    pub max_scale: f64,
    /// The smallest box scale tried before the spec is said to fail at every scale.
    #[arg(long, default_value_t = 0.01)]
    pub min_scale: f64,
    /// Seed of the Monte Carlo arms and of the search [default: the scenario's].
    #[arg(long)]
    pub seed: Option<u64>,
    /// The search's first population [default: 4 + 3 ln(dimensions), rounded up to the CPU's lanes].
    #[arg(long)]
    pub population: Option<usize>,
    #[command(flatten)]
    pub horizon: Horizon,
    /// Worker threads [default: all cores; at most 8 per core].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output file [default: results/<scenario name>_margin-<hash of the spec>.arrow]; the witness arm's
    /// scenario goes beside it (<stem>_witness.toml), the report into <stem>_report/.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub rerun: Rerun,
    #[command(flatten)]
    pub run: BackendOptions,
    /// Do not draw the PNG plot.
    #[arg(long)]
    pub no_plots: bool,
    /// No line per box scale on stderr.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Args, Debug)]
pub(super) struct SlurmArgs {
    /// Scenario file with a [sampling] table, or a built-in name.
    #[arg(default_value = "mc_robust_box50")]
    pub scenario: String,
    /// Arms of the whole sweep [default: the scenario's].
    #[arg(long)]
    pub arms: Option<u64>,
    /// Array tasks: the sweep runs as this many shards, one per task.
    #[arg(long)]
    pub tasks: u64,
    /// Slurm partition [default: the cluster's default].
    #[arg(long)]
    pub partition: Option<String>,
    /// Time limit per task, as Slurm takes it (MINUTES, HH:MM:SS, D-HH:MM:SS) [default: an
    /// estimate from a short pilot run on this machine, written in the script].
    #[arg(long)]
    pub time: Option<String>,
    /// CPUs per task (the sweep's --threads).
    #[arg(long, default_value_t = 1)]
    pub cpus_per_task: u32,
    /// GPUs per task (use with --backend gpu).
    #[arg(long)]
    pub gpus_per_task: Option<u32>,
    /// Folder for the scripts, the scenario, the shards, the logs and the merged file
    /// [default: results/<scenario name>-slurm].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Submit both jobs with sbatch and print their ids.
    #[arg(long)]
    pub submit: bool,
    /// Replace the scripts of an earlier `rled slurm` in the folder.
    #[arg(long)]
    pub force: bool,
    /// Seed of the sweep [default: the scenario's].
    #[arg(long)]
    pub seed: Option<u64>,
    #[command(flatten)]
    pub horizon: Horizon,
    #[command(flatten)]
    pub run: BackendOptions,
    #[command(flatten)]
    pub rows: RowOptions,
}
