//! `rled compare`: sweeps side by side, the pairing of runs over the same
//! arms (and of runs that share only their random numbers), the paired
//! differences and their sign test, the files written, and bad input.

mod common;

use common::{describe, edited, ok, refused, s, tmpdir};
use rled::ResultsFile;
use std::path::Path;
use std::process::Output;

fn run(args: &[&str]) -> Output {
    common::rled_with(args, &[])
}

const QUICK: [&str; 7] = ["--arms", "8", "--t-end", "0.3", "--check-dt", "0", "--quiet"];

fn sweep(scenario: &str, out: &Path, extra: &[&str]) {
    ok(&run(&[&["sweep", scenario][..], &QUICK, &["--out", s(out)], extra].concat()));
}

/// (arm, value) of a column, NaN where null.
fn column(path: &Path, name: &str) -> Vec<(u64, f64)> {
    let f = ResultsFile::read(path).unwrap_or_else(|e| panic!("{e}"));
    f.u64_column("arm").unwrap().into_iter().zip(f.f64_column(name).unwrap()).collect()
}

/// The nearest-rank quantile, written out again here: rank ⌈p·n⌉.
fn nearest_rank(mut v: Vec<f64>, p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    let rank = ((p * v.len() as f64).ceil() as usize).max(1);
    v[rank - 1]
}

/// The two-sided sign test's p by enumeration (n ≤ 60).
fn sign_p(greater: u64, less: u64) -> f64 {
    let n = greater + less;
    let k = greater.min(less);
    let mut c: u128 = 1;
    let mut sum: u128 = 0;
    for i in 0..=k {
        sum += c;
        c = c * (n - i) as u128 / (i + 1) as u128;
    }
    (2.0 * sum as f64 / 2f64.powi(n as i32)).min(1.0)
}

/// The cells of the table row of `text` that starts with `start`.
fn row<'a>(text: &'a str, start: &str) -> Vec<&'a str> {
    let line = text.lines().find(|l| l.starts_with(start)).unwrap_or_else(|| panic!("no row {start:?} in\n{text}"));
    line.trim_matches('|').split('|').map(str::trim).collect()
}

/// The text of section `heading` (up to the next `## `).
fn section<'a>(text: &'a str, heading: &str) -> &'a str {
    let at = text.find(heading).unwrap_or_else(|| panic!("no {heading:?} in\n{text}"));
    let rest = &text[at + heading.len()..];
    &rest[..rest.find("\n## ").unwrap_or(rest.len())]
}

#[test]
fn runs_over_the_same_arms_pair_and_other_boxes_share_only_random_numbers() {
    let d = tmpdir("compare");
    let (a, b, c, e) = (d.join("a.arrow"), d.join("b.arrow"), d.join("c.arrow"), d.join("e.arrow"));
    sweep("mc_robust_box50", &a, &[]);
    // The same arms at half the step.
    sweep("mc_robust_box50", &b, &["--dt", "1.25e-5"]);
    // Another sampling box over the same seed: the same uniform draws, other values.
    let other_box = edited(
        "mc_robust_box50",
        &[
            ("name = \"mc_robust_box50\"", "name = \"compare_box30\""),
            ("scale = [0.5, 1.5]               # every link", "scale = [0.7, 1.3]               # every link"),
        ],
    );
    let box30 = d.join("compare_box30.toml");
    std::fs::write(&box30, other_box).unwrap();
    sweep(s(&box30), &c, &[]);
    // Another seed: other arms.
    sweep("mc_robust_box50", &e, &["--seed", "2"]);
    // A design sweep: its design 0 (eps_l = 0.5) pairs with the baseline's rows.
    let f = d.join("f.arrow");
    sweep("mc_robust_box50", &f, &["--design", "eps_l=0.5,2"]);

    let out = d.join("cmp");
    let o = run(&["compare", s(&a), s(&b), s(&c), s(&e), s(&f), "--out", s(&out)]);
    ok(&o);
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    let md = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(stdout.starts_with(&md), "stdout is not the markdown written:\n{stdout}");
    let html = std::fs::read_to_string(out.join("report.html")).expect("report.html");
    assert!(html.contains("<table>") && html.contains("e_tail_max"), "{html}");
    assert_eq!(common::files(&out), ["report.html", "report.md"], "staging left behind");

    // Pairing: B the same arms, C the same draws only, D none.
    let pairing = section(&md, "## Pairing");
    assert!(pairing.contains("**B pairs with A** on 8 rows; the sampled inputs are identical"), "{pairing}");
    assert!(pairing.contains("differ in `dt`"), "{pairing}");
    assert!(pairing.contains("**C pairs with A** on 8 rows; the sampled inputs differ (0 of 8 pairs identical"), "{pairing}");
    assert!(pairing.contains("share random numbers only"), "{pairing}");
    assert!(pairing.contains("`p_"), "the differing columns are the box's parameters: {pairing}");
    assert!(pairing.contains("**D does not pair with A**: they are not runs over the same arms: the seed (1 vs 2) differs"), "{pairing}");
    assert!(
        pairing.contains("**E pairs with A** on 8 rows (of A's 8 and E's 16: only those pair); the sampled inputs are identical"),
        "{pairing}"
    );
    assert!(pairing.contains("differ in `design`"), "{pairing}");
    assert!(md.contains("## Paired differences: B − A") && md.contains("## Paired differences: C − A"), "{md}");
    assert!(!md.contains("## Paired differences: D − A"), "{md}");

    // The quantile table of e_tail_max, against the files' own values.
    let ea: Vec<(u64, f64)> = column(&a, "e_tail_max");
    let eb: Vec<(u64, f64)> = column(&b, "e_tail_max");
    let table = section(&md, "### `e_tail_max`");
    let va: Vec<f64> = ea.iter().map(|x| x.1).collect();
    let vb: Vec<f64> = eb.iter().map(|x| x.1).collect();
    let cells = row(table, "| A |");
    assert_eq!(cells[1], "8");
    let min_a = va.iter().copied().fold(f64::INFINITY, f64::min);
    let max_a = va.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(cells[2], format!("{min_a:.4e}"));
    assert_eq!(cells[4], format!("{:.4e}", nearest_rank(va.clone(), 0.5)), "p50: {cells:?}");
    assert_eq!(cells[7], format!("{max_a:.4e}"));
    let diff = row(table, "| B − A |");
    let want = nearest_rank(vb.clone(), 0.5) - nearest_rank(va.clone(), 0.5);
    assert_eq!(diff[4], format!("{want:+.3e}"), "{diff:?}");
    assert_eq!(diff[1], "+0");

    // The paired differences of e_tail_max: counts and the sign test.
    let paired = section(&md, "## Paired differences: B − A");
    let cells = row(paired, "| `e_tail_max` |");
    let by_arm: std::collections::HashMap<u64, f64> = eb.iter().copied().collect();
    let diffs: Vec<f64> = ea.iter().map(|(arm, x)| by_arm[arm] - x).collect();
    let greater = diffs.iter().filter(|v| **v > 0.0).count() as u64;
    let less = diffs.iter().filter(|v| **v < 0.0).count() as u64;
    assert_eq!(cells[1], "8");
    assert_eq!(cells[2], format!("{:+.3e}", nearest_rank(diffs.clone(), 0.5)), "{cells:?}");
    assert_eq!((cells[3], cells[4]), (greater.to_string().as_str(), less.to_string().as_str()), "{cells:?}");
    assert_eq!(cells[5], (8 - greater - less).to_string());
    assert!(greater + less > 0, "halving dt changed no e_tail_max at all: {cells:?}");
    let p: f64 = cells[7].parse().unwrap_or_else(|_| panic!("p {:?}", cells[7]));
    let want = sign_p(greater, less);
    assert!((p - want).abs() <= 1e-3 * want, "p {p} vs {want}");

    // By default, beside the first file.
    ok(&run(&["compare", s(&a), s(&b)]));
    assert!(d.join("a_compare").join("report.md").is_file() && d.join("a_compare").join("report.html").is_file());
}

#[test]
fn diverged_arms_are_counted_and_shown() {
    let d = tmpdir("compare-diverged");
    let (a, b) = (d.join("a.arrow"), d.join("b.arrow"));
    sweep("mc_robust_box50", &a, &[]);
    // A step far too large: arms diverge.
    let o = run(&[&["sweep", "mc_robust_box50"][..], &QUICK, &["--dt", "2e-3", "--out", s(&b)]].concat());
    assert!(b.is_file(), "{}", describe(&o));
    let diverged = ResultsFile::read(&b).unwrap().str_column("status").unwrap().iter().filter(|v| *v != "ok").count();
    assert!(diverged > 0, "no arm diverged at dt = 2e-3");
    let o = run(&["compare", s(&a), s(&b), "--out", s(&d.join("cmp"))]);
    ok(&o);
    let md = String::from_utf8_lossy(&o.stdout);
    let files = row(&md, "| B |");
    assert_eq!(files[15], diverged.to_string(), "the diverged column: {files:?}");
    assert!(md.contains(&format!("B: {diverged} of 8 rows")), "{md}");
    assert!(md.contains(&format!("Pairs with a row not ok: 0 in A only, {diverged} in B only, 0 in both.")), "{md}");
    let cells = row(section(&md, "## Paired differences: B − A"), "| `e_tail_max` |");
    assert_eq!(cells[6], diverged.to_string(), "left out: {cells:?}");
}

#[test]
fn bad_input_exits_2_naming_the_file() {
    let d = tmpdir("compare-bad");
    let a = d.join("a.arrow");
    sweep("mc_robust_box50", &a, &[]);
    refused(&run(&["compare", s(&a)]), "at least two");
    let missing = d.join("missing.arrow");
    refused(&run(&["compare", s(&a), s(&missing)]), s(&missing));
    let text = d.join("text.arrow");
    std::fs::write(&text, "not an arrow file").unwrap();
    refused(&run(&["compare", s(&a), s(&text)]), s(&text));
    let bytes = std::fs::read(&a).unwrap();
    let cut = d.join("cut.arrow");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    refused(&run(&["compare", s(&cut), s(&a)]), s(&cut));
    // A single run's trajectory, and a worst-case search's file.
    ok(&run(&["simulate", "paper_fig2", "--t-end", "0.01", "--no-plots", "--out", s(&d.join("sim"))]));
    let trajectory = d.join("sim").join("trajectory.arrow");
    assert!(trajectory.is_file());
    refused(&run(&["compare", s(&a), s(&trajectory)]), s(&trajectory));
    let worst = d.join("worst.arrow");
    ok(&run(&["worst", "mc_robust_box50", "--budget", "32", "--t-end", "0.05", "-q", "--no-plots", "--out", s(&worst)]));
    let o = run(&["compare", s(&a), s(&worst)]);
    refused(&o, s(&worst));
    assert!(String::from_utf8_lossy(&o.stderr).contains("sweep"), "{}", describe(&o));
    assert!(!d.join("a_compare").exists(), "a refused comparison wrote its folder");
}

#[test]
fn an_n_link_sweep_compares_with_a_paper_arm_sweep_but_does_not_pair() {
    let d = tmpdir("compare-kinds");
    let (chain, paper) = (d.join("chain.arrow"), d.join("paper.arrow"));
    ok(&run(&["sweep", "mc_puma560_box30", "--arms", "4", "--t-end", "0.02", "--check-dt", "0", "--quiet", "--out", s(&chain)]));
    sweep("mc_robust_box50", &paper, &[]);
    let o = run(&["compare", s(&chain), s(&paper), "--out", s(&d.join("cmp"))]);
    ok(&o);
    let md = String::from_utf8_lossy(&o.stdout);
    assert!(row(&md, "| A |")[4] == "n-link (6 joints)" && row(&md, "| B |")[4] == "paper 2-link", "{md}");
    assert!(
        md.contains("**B does not pair with A**: they are not runs over the same arms: the arm kind (n-link (6 joints) vs paper 2-link)"),
        "{md}"
    );
    // The statistics of the table are both kinds'; the n-link bounds c̄, ḡ are the n-link file's only.
    assert!(md.contains("### `e_tail_max`") && md.contains("### `V_tail_max`"), "{md}");
    assert!(md.contains("not compared: `c_bar`, `g_bar`"), "{md}");
    assert!(!md.contains("## Paired differences"), "{md}");
}
