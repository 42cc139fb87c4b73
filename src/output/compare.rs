//! `rled compare`: two or more sweep results files side by side. For every
//! statistic column the files share: the count and nearest-rank quantiles
//! of each file and their differences to the first file (the baseline);
//! and, where a file runs over the same arms as the baseline (same seed,
//! sampling method and arm count: common random numbers), the per-arm
//! paired differences with an exact two-sided sign test.
//!
//! Plain functions of the files' columns: the reading and checking of the
//! files is the caller's (`cli::compare`), the numbers are here, the text
//! in [`Comparison::markdown`].

use crate::montecarlo::results::{columns as names, ResultsFile};
use crate::montecarlo::run_info::RunInfo;
use crate::output::sweep_report::is_input;
use crate::scenario::is_chain_text;
use arrow_schema::DataType;
use std::collections::HashMap;
use std::fmt::Write as _;

/// The quantiles of the tables, in per mille (nearest rank), beside min and max.
pub(crate) const QUANTILES_PER_MILLE: [u64; 4] = [50, 500, 950, 990];

/// The header of a quantile, `p5`, `p50`, `p99.9`.
fn quantile_label(per_mille: u64) -> String {
    if per_mille.is_multiple_of(10) {
        format!("p{}", per_mille / 10)
    } else {
        format!("p{}.{}", per_mille / 10, per_mille % 10)
    }
}

/// The nearest-rank quantile of `sorted` (ascending, not empty) at
/// `per_mille`/1000: the value of rank ⌈p·n⌉ (at least 1), computed in
/// integers so that no rounding moves a rank. The same definition as
/// `rled report`'s quantiles.
pub(crate) fn nearest_rank(sorted: &[f64], per_mille: u64) -> f64 {
    let n = sorted.len() as u64;
    let rank = (per_mille * n).div_ceil(1000).clamp(1, n);
    sorted[(rank - 1) as usize]
}

/// The distribution of one statistic in one file, over its finite values.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Summary {
    /// Finite values (ok rows with a value).
    pub(crate) n: usize,
    pub(crate) min: f64,
    /// At [`QUANTILES_PER_MILLE`].
    pub(crate) quantiles: [f64; 4],
    pub(crate) max: f64,
}

impl Summary {
    /// The summary of the finite values of `values` (None if there are none).
    pub(crate) fn of(values: &[f64]) -> Option<Summary> {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        Some(Summary { n: v.len(), min: v[0], quantiles: QUANTILES_PER_MILLE.map(|p| nearest_rank(&v, p)), max: v[v.len() - 1] })
    }

    /// min, the quantiles, max, in table order.
    fn values(&self) -> [f64; 6] {
        let q = self.quantiles;
        [self.min, q[0], q[1], q[2], q[3], self.max]
    }
}

/// ln C(n, k) for every k = 0..=m, by the recurrence
/// C(n, k+1) = C(n, k)·(n−k)/(k+1): each step's ratio is one rounded
/// division and one logarithm, and the steps are summed with Kahan's
/// compensation, so that the error of ln C stays near one rounding of
/// the sum rather than growing with m.
fn ln_binomials(n: u64, m: u64) -> Vec<f64> {
    let mut out = Vec::with_capacity(m as usize + 1);
    let (mut sum, mut carry) = (0.0f64, 0.0f64);
    out.push(sum);
    for k in 0..m {
        let step = ((n - k) as f64 / (k + 1) as f64).ln() - carry;
        let next = sum + step;
        carry = (next - sum) - step;
        sum = next;
        out.push(sum);
    }
    out
}

/// The natural log of the two-sided exact sign test's p-value for
/// `greater` arms with B > A and `less` with B < A (ties dropped):
/// p = min(1, 2 · P(X ≤ min(greater, less))) for X ~ Binomial(n, ½),
/// n = greater + less. Computed in log space (log-sum-exp over the
/// terms, the largest factored out), so it neither overflows nor
/// underflows for any n; p itself is `exp` of it. None when n = 0.
pub(crate) fn sign_test_ln_p(greater: u64, less: u64) -> Option<f64> {
    let n = greater + less;
    if n == 0 {
        return None;
    }
    // 2·P(X ≤ k) ≥ 1 exactly when k ≥ (n − 1)/2: p = 1, not a rounding of it.
    if greater.abs_diff(less) <= 1 {
        return Some(0.0);
    }
    let k = greater.min(less);
    let terms = ln_binomials(n, k);
    // k ≤ n/2: the terms grow with their index, the last is the largest.
    let top = terms[k as usize];
    let sum: f64 = terms.iter().map(|t| (t - top).exp()).sum();
    // ln(2 · e^top · sum / 2ⁿ).
    let ln_p = (top - (n - 1) as f64 * std::f64::consts::LN_2) + sum.ln();
    Some(ln_p.min(0.0))
}

/// A p-value from its natural log, as text: four significant digits, or
/// a power of ten where it is below what an f64 holds.
fn fmt_p(ln_p: Option<f64>) -> String {
    match ln_p {
        None => "–".into(),
        Some(l) if l >= 0.0 => "1".into(),
        Some(l) if l > -700.0 => format!("{:.3e}", l.exp()),
        Some(l) => format!("≈1e{}", (l / std::f64::consts::LN_10).round() as i64),
    }
}

fn fmt(v: f64) -> String {
    if v.is_nan() {
        "–".into()
    } else {
        format!("{v:.4e}")
    }
}

fn fmt_diff(v: f64) -> String {
    if v.is_nan() {
        "–".into()
    } else {
        format!("{v:+.3e}")
    }
}

/// Text for a Markdown table cell: `|` would end the cell.
fn cell(text: &str) -> String {
    text.replace('|', "\\|")
}

/// The label of the file at `i`: A, B, …, Z, then F27, F28, ….
pub(crate) fn label(i: usize) -> String {
    if i < 26 {
        ((b'A' + i as u8) as char).to_string()
    } else {
        format!("F{}", i + 1)
    }
}

/// What a comparison reads of one file.
pub(crate) struct Sweep<'a> {
    /// The path as the user gave it.
    pub(crate) path: String,
    pub(crate) file: &'a ResultsFile,
}

/// One file's line in the table of files.
#[derive(Clone, Debug)]
pub(crate) struct FileSummary {
    pub(crate) label: String,
    pub(crate) path: String,
    pub(crate) scenario: String,
    pub(crate) controller: String,
    /// "paper 2-link" or "n-link (N joints)".
    pub(crate) kind: String,
    pub(crate) seed: Option<u64>,
    pub(crate) method: Option<String>,
    pub(crate) arms: Option<u64>,
    pub(crate) designs: usize,
    pub(crate) dt: f64,
    pub(crate) t_end: f64,
    pub(crate) precision: String,
    pub(crate) backend: String,
    pub(crate) rows: usize,
    pub(crate) ok: usize,
    pub(crate) diverged: usize,
    /// Rows whose status is neither `ok` nor `diverged`.
    pub(crate) other: usize,
    /// Arms missing from an incomplete file.
    pub(crate) missing: Option<u64>,
}

/// Whether the sampled inputs of paired rows are the same values.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Inputs {
    /// Every sampled input of every pair is the same, bit for bit.
    Identical,
    /// Some differ (another box over the same uniform draws, say): on how
    /// many pairs all are identical, and which columns differ somewhere.
    SharedDraws { identical_pairs: usize, differing: Vec<String> },
}

/// One statistic of a paired comparison.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct PairedStat {
    pub(crate) name: String,
    /// Pairs where both values are finite.
    pub(crate) used: usize,
    /// Median (nearest rank) of B − A over those.
    pub(crate) median: Option<f64>,
    pub(crate) greater: u64,
    pub(crate) less: u64,
    pub(crate) ties: u64,
    /// Pairs where one side or both has no finite value (diverged, or the
    /// controller has no such statistic).
    pub(crate) missing: usize,
    /// ln of the two-sided sign test's p-value.
    pub(crate) ln_p: Option<f64>,
}

/// A file paired with the baseline, row by row.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Paired {
    /// Rows with the same (design, arm) in both files.
    pub(crate) pairs: usize,
    /// The rows of the baseline and of the other file.
    pub(crate) rows: [usize; 2],
    pub(crate) inputs: Inputs,
    /// Pairs whose row is not `ok` in the baseline only, in the other
    /// file only, in both.
    pub(crate) not_ok: [usize; 3],
    /// The fields in which the two runs' records differ (what was changed).
    pub(crate) run_differences: Vec<&'static str>,
    pub(crate) stats: Vec<PairedStat>,
}

/// Whether and how a file pairs with the baseline.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Pairing {
    /// The index of the file.
    pub(crate) file: usize,
    /// Its pairing, or why it does not pair.
    pub(crate) outcome: Result<Paired, String>,
}

/// One statistic across the files.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct StatComparison {
    pub(crate) name: String,
    /// Per file, None where it has no finite value.
    pub(crate) per_file: Vec<Option<Summary>>,
}

/// Two or more sweeps compared.
pub(crate) struct Comparison {
    pub(crate) files: Vec<FileSummary>,
    /// The statistics every file has and at least one has a value of.
    pub(crate) stats: Vec<StatComparison>,
    /// Statistics every file has but none has a value of.
    pub(crate) empty: Vec<String>,
    /// Statistic columns some files have and others lack.
    pub(crate) not_shared: Vec<String>,
    /// Each file after the first, against the first.
    pub(crate) pairings: Vec<Pairing>,
}

/// The statistic columns of a file: its Float64 columns that are neither
/// sampled inputs nor design values (`d_<name>`), in file order.
fn statistic_names(file: &ResultsFile) -> Vec<String> {
    file.schema
        .fields()
        .iter()
        .filter(|f| f.data_type() == &DataType::Float64 && !is_input(f.name()) && !f.name().starts_with("d_"))
        .map(|f| f.name().clone())
        .collect()
}

/// The sampled-input columns of a file, in file order.
fn input_names(file: &ResultsFile) -> Vec<String> {
    file.schema.fields().iter().filter(|f| f.data_type() == &DataType::Float64 && is_input(f.name())).map(|f| f.name().clone()).collect()
}

/// The arm kind of a run, in words.
fn arm_kind(file: &ResultsFile) -> String {
    if is_chain_text(&file.run.scenario_text) {
        let joints = file.schema.fields().iter().filter(|f| f.name().starts_with("e0_")).count();
        format!("n-link ({joints} joints)")
    } else {
        "paper 2-link".into()
    }
}

/// The (design, arm) key of each row: design 0 where the file has no design column.
fn keys(file: &ResultsFile) -> Vec<(u64, u64)> {
    let arms = file.u64_column(names::ARM).unwrap_or_default();
    let designs = file.u64_column(names::DESIGN).unwrap_or_else(|| vec![0; arms.len()]);
    designs.into_iter().zip(arms).collect()
}

fn status(file: &ResultsFile) -> Vec<String> {
    file.str_column(names::STATUS).unwrap_or_default()
}

fn summarize(i: usize, s: &Sweep) -> FileSummary {
    let run = &s.file.run;
    let status = status(s.file);
    let ok = status.iter().filter(|v| *v == "ok").count();
    let diverged = status.iter().filter(|v| *v == "diverged").count();
    FileSummary {
        label: label(i),
        path: s.path.clone(),
        scenario: run.scenario.clone(),
        controller: run.controller.clone(),
        kind: arm_kind(s.file),
        seed: run.seed,
        method: run.method.clone(),
        arms: run.arms,
        designs: run.design.as_ref().map_or(1, |d| d.designs.len()),
        dt: run.dt,
        t_end: run.t_end,
        precision: run.precision.clone(),
        backend: run.backend.clone(),
        rows: s.file.rows(),
        ok,
        diverged,
        other: status.len() - ok - diverged,
        missing: s.file.incomplete().map(|i| i.count()),
    }
}

/// Why two runs' arms are not the same arms (empty when they are): what
/// of the arm kind, seed, sampling method, arm count and sampled-input
/// columns differs.
fn why_not_paired(a: &ResultsFile, b: &ResultsFile) -> Vec<String> {
    let (ra, rb): (&RunInfo, &RunInfo) = (&a.run, &b.run);
    let mut why = Vec::new();
    let (ka, kb) = (arm_kind(a), arm_kind(b));
    if ka != kb {
        why.push(format!("the arm kind ({ka} vs {kb})"));
    }
    let shown = |v: &Option<u64>| v.map_or("none".to_string(), |v| v.to_string());
    if ra.seed != rb.seed || ra.seed.is_none() {
        why.push(format!("the seed ({} vs {})", shown(&ra.seed), shown(&rb.seed)));
    }
    if ra.method != rb.method || ra.method.is_none() {
        let m = |v: &Option<String>| v.clone().unwrap_or_else(|| "none".into());
        why.push(format!("the sampling method ({} vs {})", m(&ra.method), m(&rb.method)));
    }
    if ra.arms != rb.arms || ra.arms.is_none() {
        why.push(format!("the arm count ({} vs {})", shown(&ra.arms), shown(&rb.arms)));
    }
    if ka == kb {
        let (ia, ib) = (input_names(a), input_names(b));
        if ia != ib {
            let only_a: Vec<&String> = ia.iter().filter(|n| !ib.contains(n)).collect();
            let only_b: Vec<&String> = ib.iter().filter(|n| !ia.contains(n)).collect();
            why.push(format!(
                "the sampled inputs (columns only in the baseline: {}; only in the other: {}), so the draws do not line up",
                list(&only_a),
                list(&only_b)
            ));
        }
    }
    why
}

/// Up to 8 names, then how many more.
fn list<S: AsRef<str>>(names: &[S]) -> String {
    if names.is_empty() {
        return "none".into();
    }
    let mut out: Vec<String> = names.iter().take(8).map(|n| format!("`{}`", n.as_ref())).collect();
    if names.len() > 8 {
        out.push(format!("and {} more", names.len() - 8));
    }
    out.join(", ")
}

/// The rows of `b` paired with those of `a` by (design, arm): (row in a, row in b).
fn pair_rows(a: &ResultsFile, b: &ResultsFile) -> Vec<(usize, usize)> {
    let index: HashMap<(u64, u64), usize> = keys(b).into_iter().enumerate().map(|(i, k)| (k, i)).collect();
    keys(a).into_iter().enumerate().filter_map(|(i, k)| index.get(&k).map(|&j| (i, j))).collect()
}

fn columns_of(file: &ResultsFile, names: &[String]) -> Vec<Vec<f64>> {
    names.iter().map(|n| file.f64_column(n).unwrap_or_else(|| vec![f64::NAN; file.rows()])).collect()
}

/// The paired comparison of `b` against `a` over `stats`, or why there is none.
fn pair(a: &ResultsFile, b: &ResultsFile, stats: &[String]) -> Result<Paired, String> {
    let why = why_not_paired(a, b);
    if !why.is_empty() {
        return Err(format!("they are not runs over the same arms: {} differ{}", why.join(", "), if why.len() == 1 { "s" } else { "" }));
    }
    let rows = pair_rows(a, b);
    if rows.is_empty() {
        let range = |f: &ResultsFile| f.run.arm_range.map_or("no arms".to_string(), |r| r.to_string());
        return Err(format!(
            "they share seed, method and arm count, but no (design, arm) row: the baseline holds {}, the other {}",
            range(a),
            range(b)
        ));
    }
    let inputs = input_names(a);
    let (ia, ib) = (columns_of(a, &inputs), columns_of(b, &inputs));
    let mut identical_pairs = 0;
    let mut differing = vec![false; inputs.len()];
    for &(i, j) in &rows {
        let mut same = true;
        for (k, d) in differing.iter_mut().enumerate() {
            if ia[k][i].to_bits() != ib[k][j].to_bits() {
                *d = true;
                same = false;
            }
        }
        identical_pairs += usize::from(same);
    }
    let inputs = if identical_pairs == rows.len() {
        Inputs::Identical
    } else {
        Inputs::SharedDraws {
            identical_pairs,
            differing: inputs.iter().zip(&differing).filter(|(_, d)| **d).map(|(n, _)| n.clone()).collect(),
        }
    };
    let (sa, sb) = (status(a), status(b));
    let mut not_ok = [0; 3];
    for &(i, j) in &rows {
        match (sa[i] == "ok", sb[j] == "ok") {
            (false, true) => not_ok[0] += 1,
            (true, false) => not_ok[1] += 1,
            (false, false) => not_ok[2] += 1,
            (true, true) => {}
        }
    }
    let (va, vb) = (columns_of(a, stats), columns_of(b, stats));
    let stats = stats
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let (mut greater, mut less, mut ties) = (0, 0, 0);
            let mut diffs = Vec::with_capacity(rows.len());
            for &(i, j) in &rows {
                let (x, y) = (va[k][i], vb[k][j]);
                if !(x.is_finite() && y.is_finite()) {
                    continue;
                }
                match y.partial_cmp(&x) {
                    Some(std::cmp::Ordering::Greater) => greater += 1,
                    Some(std::cmp::Ordering::Less) => less += 1,
                    _ => ties += 1,
                }
                diffs.push(y - x);
            }
            diffs.sort_by(f64::total_cmp);
            PairedStat {
                name: name.clone(),
                used: diffs.len(),
                median: (!diffs.is_empty()).then(|| nearest_rank(&diffs, 500)),
                greater,
                less,
                ties,
                missing: rows.len() - diffs.len(),
                ln_p: sign_test_ln_p(greater, less),
            }
        })
        .collect();
    Ok(Paired { pairs: rows.len(), rows: [a.rows(), b.rows()], inputs, not_ok, run_differences: a.run.differences(&b.run), stats })
}

impl Comparison {
    /// The comparison of `sweeps` (at least two), the first the baseline.
    /// An error (naming the files) where they share no statistic column.
    pub(crate) fn new(sweeps: &[Sweep]) -> Result<Comparison, String> {
        if sweeps.len() < 2 {
            return Err(format!("a comparison needs at least two results files, got {}", sweeps.len()));
        }
        let files: Vec<FileSummary> = sweeps.iter().enumerate().map(|(i, s)| summarize(i, s)).collect();
        let per_file: Vec<Vec<String>> = sweeps.iter().map(|s| statistic_names(s.file)).collect();
        let shared: Vec<String> = per_file[0].iter().filter(|n| per_file.iter().all(|f| f.contains(*n))).cloned().collect();
        if shared.is_empty() {
            let kinds: Vec<String> = files.iter().map(|f| format!("{} ({}: {})", f.path, f.label, f.kind)).collect();
            return Err(format!("the files share no statistic column: {}", kinds.join(", ")));
        }
        let mut not_shared: Vec<String> = Vec::new();
        for n in per_file.iter().flatten() {
            if !shared.contains(n) && !not_shared.contains(n) {
                not_shared.push(n.clone());
            }
        }
        let mut stats = Vec::new();
        let mut empty = Vec::new();
        for name in &shared {
            let per_file: Vec<Option<Summary>> = sweeps.iter().map(|s| s.file.f64_column(name).and_then(|v| Summary::of(&v))).collect();
            if per_file.iter().all(Option::is_none) {
                empty.push(name.clone());
            } else {
                stats.push(StatComparison { name: name.clone(), per_file });
            }
        }
        let stat_names: Vec<String> = stats.iter().map(|s| s.name.clone()).collect();
        let pairings = (1..sweeps.len()).map(|i| Pairing { file: i, outcome: pair(sweeps[0].file, sweeps[i].file, &stat_names) }).collect();
        Ok(Comparison { files, stats, empty, not_shared, pairings })
    }

    /// The comparison as Markdown (also what is printed).
    pub(crate) fn markdown(&self) -> String {
        let mut o = String::new();
        let w = &mut o;
        let base = &self.files[0];
        let _ = writeln!(w, "# Sweep comparison: {} files, baseline {} (`{}`)\n", self.files.len(), base.label, cell(&base.path));
        self.files_table(w);
        self.pairing_text(w);
        self.quantile_tables(w);
        self.paired_tables(w);
        o
    }

    fn files_table(&self, w: &mut String) {
        let _ = writeln!(w, "## Files\n");
        let _ = writeln!(
            w,
            "| | file | scenario | controller | arm | seed | method | arms | designs | dt [s] | t_end [s] | precision | backend | rows | ok | diverged | other status | missing arms |"
        );
        let _ = writeln!(w, "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
        for f in &self.files {
            let opt = |v: Option<u64>| v.map_or("–".to_string(), |v| v.to_string());
            let _ = writeln!(
                w,
                "| {} | `{}` | {} | {} | {} | {} | {} | {} | {} | {:e} | {} | {} | {} | {} | {} | {} | {} | {} |",
                f.label,
                cell(&f.path),
                cell(&f.scenario),
                f.controller,
                f.kind,
                opt(f.seed),
                cell(f.method.as_deref().unwrap_or("–")),
                opt(f.arms),
                f.designs,
                f.dt,
                f.t_end,
                f.precision,
                f.backend,
                f.rows,
                f.ok,
                f.diverged,
                f.other,
                opt(f.missing),
            );
        }
        let _ = writeln!(w);
        let not_ok: Vec<String> =
            self.files.iter().filter(|f| f.ok < f.rows).map(|f| format!("{}: {} of {} rows", f.label, f.rows - f.ok, f.rows)).collect();
        if !not_ok.is_empty() {
            let _ = writeln!(
                w,
                "**Rows not ok** (diverged arms, or another status), which have no statistics and are left out of every quantile below: {}.\n",
                not_ok.join("; ")
            );
        }
        for f in self.files.iter().filter(|f| f.missing.is_some()) {
            let _ = writeln!(
                w,
                "> **INCOMPLETE**: {} is missing {} arms; its numbers are over the arms present only.\n",
                f.label,
                f.missing.unwrap_or(0)
            );
        }
        if !self.not_shared.is_empty() {
            let _ = writeln!(w, "Columns not in every file, not compared: {}.\n", list(&self.not_shared));
        }
        if !self.empty.is_empty() {
            let _ = writeln!(w, "Columns without a value in any file (the controller has no such statistic): {}.\n", list(&self.empty));
        }
    }

    fn pairing_text(&self, w: &mut String) {
        let _ = writeln!(w, "## Pairing\n");
        let _ = writeln!(
            w,
            "A file pairs with the baseline when its run record has the same arm kind, seed, sampling method and arm count, and the same sampled-input columns: arm i is then drawn from the same random numbers in both (common random numbers). Rows pair by (design, arm).\n"
        );
        let a = &self.files[0].label;
        for p in &self.pairings {
            let b = &self.files[p.file].label;
            match &p.outcome {
                Err(why) => {
                    let _ = writeln!(w, "- **{b} does not pair with {a}**: {why}. Only the quantiles compare them.");
                }
                Ok(x) => {
                    let inputs = match &x.inputs {
                        Inputs::Identical => "the sampled inputs are identical, bit for bit, on every pair: the same arms".to_string(),
                        Inputs::SharedDraws { identical_pairs, differing } => format!(
                            "the sampled inputs differ ({} of {} pairs identical; differing columns: {}): the runs share random numbers only (another box over the same uniform draws), not the arms' values",
                            identical_pairs,
                            x.pairs,
                            list(differing)
                        ),
                    };
                    let changed = if x.run_differences.is_empty() {
                        "their run records do not differ".to_string()
                    } else {
                        format!("their run records differ in {}", list(&x.run_differences))
                    };
                    let of = if x.rows == [x.pairs; 2] {
                        String::new()
                    } else {
                        format!(" (of {a}'s {} and {b}'s {}: only those pair)", x.rows[0], x.rows[1])
                    };
                    let _ = writeln!(w, "- **{b} pairs with {a}** on {} rows{of}; {inputs}; {changed}.", x.pairs);
                    let [a_only, b_only, both] = x.not_ok;
                    if a_only + b_only + both > 0 {
                        let _ = writeln!(w, "  Pairs with a row not ok: {a_only} in {a} only, {b_only} in {b} only, {both} in both.");
                    }
                }
            }
        }
        let _ = writeln!(w);
    }

    fn quantile_tables(&self, w: &mut String) {
        let _ = writeln!(w, "## Quantiles\n");
        let q: Vec<String> = QUANTILES_PER_MILLE.iter().map(|&p| quantile_label(p)).collect();
        let _ = writeln!(
            w,
            "Per statistic: over each file's finite values (n), the minimum, the nearest-rank quantiles {} and the maximum; then each file's difference to the baseline {}.\n",
            q.join(", "),
            self.files[0].label
        );
        for s in &self.stats {
            let _ = writeln!(w, "### `{}`\n", s.name);
            let _ = writeln!(w, "| | n | min | {} | max |", q.join(" | "));
            let _ = writeln!(w, "|---|---|---|{}---|", "---|".repeat(q.len()));
            for (f, summary) in self.files.iter().zip(&s.per_file) {
                match summary {
                    Some(x) => {
                        let v: Vec<String> = x.values().iter().map(|v| fmt(*v)).collect();
                        let _ = writeln!(w, "| {} | {} | {} |", f.label, x.n, v.join(" | "));
                    }
                    None => {
                        let _ = writeln!(w, "| {} | 0 | {} |", f.label, ["–"; 6].join(" | "));
                    }
                }
            }
            for (f, summary) in self.files.iter().zip(&s.per_file).skip(1) {
                let (n, v) = match (&s.per_file[0], summary) {
                    (Some(a), Some(b)) => {
                        let (va, vb) = (a.values(), b.values());
                        let d: Vec<String> = va.iter().zip(&vb).map(|(x, y)| fmt_diff(y - x)).collect();
                        (format!("{:+}", b.n as i64 - a.n as i64), d.join(" | "))
                    }
                    _ => ("–".to_string(), ["–"; 6].join(" | ")),
                };
                let _ = writeln!(w, "| {} − {} | {n} | {v} |", f.label, self.files[0].label);
            }
            let _ = writeln!(w);
        }
    }

    fn paired_tables(&self, w: &mut String) {
        let a = &self.files[0].label;
        for p in &self.pairings {
            let Ok(x) = &p.outcome else { continue };
            let b = &self.files[p.file].label;
            let _ = writeln!(w, "## Paired differences: {b} − {a}\n");
            let _ = writeln!(
                w,
                "Over the {} paired rows, per statistic: the pairs where both values are finite, the median (nearest rank) of {b} − {a}, how many arms have {b} > {a}, {b} < {a} and {b} = {a}, the pairs left out (a side without a finite value: diverged, or no such statistic), and the two-sided exact sign test's p-value for \"{b} > {a} and {b} < {a} are equally likely\" (ties dropped).\n",
                x.pairs
            );
            let _ = writeln!(w, "| statistic | pairs | median {b} − {a} | {b} > {a} | {b} < {a} | ties | left out | sign test p |");
            let _ = writeln!(w, "|---|---|---|---|---|---|---|---|");
            for s in &x.stats {
                let _ = writeln!(
                    w,
                    "| `{}` | {} | {} | {} | {} | {} | {} | {} |",
                    s.name,
                    s.used,
                    s.median.map_or("–".into(), fmt_diff),
                    s.greater,
                    s.less,
                    s.ties,
                    s.missing,
                    fmt_p(s.ln_p)
                );
            }
            let _ = writeln!(w);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The two-sided sign test's p by exact integers: 2·Σ_{i≤k} C(n, i) / 2ⁿ, capped at 1.
    fn exact_p(greater: u64, less: u64) -> f64 {
        let n = greater + less;
        assert!(n <= 120);
        let k = greater.min(less);
        let mut c: u128 = 1;
        let mut sum: u128 = 0;
        for i in 0..=k {
            sum += c;
            c = c * (n - i) as u128 / (i + 1) as u128;
        }
        (2.0 * sum as f64 / 2f64.powi(n as i32)).min(1.0)
    }

    #[test]
    fn the_sign_test_matches_an_exact_enumeration_of_the_binomial() {
        for n in 1..=120u64 {
            for greater in 0..=n {
                let p = sign_test_ln_p(greater, n - greater).unwrap().exp();
                let want = exact_p(greater, n - greater);
                assert!((p - want).abs() <= 1e-12 * want, "n = {n}, greater = {greater}: {p} vs {want}");
            }
        }
        assert_eq!(sign_test_ln_p(0, 0), None);
    }

    #[test]
    fn the_sign_test_matches_known_values() {
        let p = |g, l| sign_test_ln_p(g, l).unwrap().exp();
        // 2/2^10, 2(1+10+45)/2^10, 2(1+20+190+1140+4845+15504)/2^20.
        assert!((p(0, 10) - 0.001953125).abs() < 1e-17);
        assert!((p(8, 2) - 0.109375).abs() < 1e-15);
        assert!((p(5, 15) - 43400.0 / 1048576.0).abs() < 1e-15);
        assert_eq!(p(5, 5), 1.0);
        assert_eq!(p(1, 0), 1.0);
        // 2·(1 + 5 + 10)/32 is 1 exactly, shown as 1.
        assert_eq!(sign_test_ln_p(3, 2), Some(0.0));
        assert_eq!(fmt_p(sign_test_ln_p(3, 2)), "1");
        // Large n, computed independently with Python's exact integers
        // (2·Σ_{i≤k} C(n, i) as an int, over 2ⁿ as a Fraction, to float):
        // n = 1000, k = 450 and n = 100000, k = 49500.
        let rel = |got: f64, want: f64| (got - want).abs() / want;
        assert!(rel(p(450, 550), 0.0017305360849763176) < 1e-10, "{}", p(450, 550));
        assert!(rel(p(50500, 49500), 0.0015823598788515956) < 1e-9, "{}", p(50500, 49500));
        // Far below an f64: ln p = ln 2 − 3000 ln 2.
        let l = sign_test_ln_p(0, 3000).unwrap();
        assert!((l - (1.0 - 3000.0) * std::f64::consts::LN_2).abs() < 1e-9, "{l}");
        assert_eq!(fmt_p(Some(l)), "≈1e-903");
    }

    #[test]
    fn quantiles_are_nearest_rank_over_the_finite_values() {
        // 1..=10 shuffled, with values that are not finite.
        let v = [7.0, 3.0, f64::NAN, 10.0, 1.0, 9.0, f64::INFINITY, 2.0, 8.0, 4.0, 6.0, 5.0, f64::NEG_INFINITY];
        let s = Summary::of(&v).unwrap();
        // Ranks ⌈0.05·10⌉ = 1, ⌈5⌉ = 5, ⌈9.5⌉ = 10, ⌈9.9⌉ = 10.
        assert_eq!(s, Summary { n: 10, min: 1.0, quantiles: [1.0, 5.0, 10.0, 10.0], max: 10.0 });
        // 0..100: ranks 5, 50, 95, 99 hold 4, 49, 94, 98.
        let v: Vec<f64> = (0..100).rev().map(f64::from).collect();
        let s = Summary::of(&v).unwrap();
        assert_eq!(s.quantiles, [4.0, 49.0, 94.0, 98.0]);
        assert_eq!((s.n, s.min, s.max), (100, 0.0, 99.0));
        // n = 20: 0.95·20 is 19 exactly in integers (in floats it is not
        // safe to take the ceiling of): rank 19.
        let v: Vec<f64> = (1..=20).map(f64::from).collect();
        assert_eq!(Summary::of(&v).unwrap().quantiles, [1.0, 10.0, 19.0, 20.0]);
        assert_eq!(Summary::of(&[f64::NAN]), None);
        assert_eq!(Summary::of(&[3.5]).unwrap().quantiles, [3.5; 4]);
    }

    #[test]
    fn labels_and_quantile_headers() {
        assert_eq!([label(0), label(1), label(25), label(26)], ["A", "B", "Z", "F27"]);
        assert_eq!(quantile_label(50), "p5");
        assert_eq!(quantile_label(999), "p99.9");
    }
}
