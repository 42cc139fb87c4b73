//! A sweep as a Slurm job array (docs/cluster.md): the shard each task
//! computes, from the array's environment ([`array_shard`]), and the words
//! and time limits of the job scripts that `rled slurm` writes.

use super::shard::{Shard, ShardError};

/// The shard of `--shard slurm` or `--shard slurm/N` from the job array's
/// environment (`env`): with N given, K = SLURM_ARRAY_TASK_ID (so that a
/// task resubmitted alone, `sbatch --array=7`, keeps its shard); without,
/// K and N from the array's id, minimum, step and count or maximum, so that
/// arrays that start at 1 or step work too.
pub(crate) fn array_shard(spec: &str, env: impl Fn(&str) -> Option<String>) -> Result<Shard, ShardError> {
    array_shard_text(spec, env).map_err(ShardError)
}

fn array_shard_text(spec: &str, env: impl Fn(&str) -> Option<String>) -> Result<Shard, String> {
    let var = |name: &str| -> Result<Option<u64>, String> {
        match env(name) {
            None => Ok(None),
            Some(v) => v.trim().parse().map(Some).map_err(|_| format!("--shard {spec}: {name} = {v:?} is not a whole number")),
        }
    };
    let Some(id) = var("SLURM_ARRAY_TASK_ID")? else {
        return Err(format!(
            "--shard {spec}: SLURM_ARRAY_TASK_ID is not set, so this is not a task of a Slurm job array (submit it with sbatch --array, or give --shard K/N)"
        ));
    };
    if let Some(n) = spec.strip_prefix("slurm/") {
        let count: u64 = n.trim().parse().map_err(|_| format!("--shard slurm/N needs a whole number N, got {spec}"))?;
        if id >= count {
            return Err(format!("--shard {spec}: SLURM_ARRAY_TASK_ID = {id} is not one of the {count} shards 0..{count}"));
        }
        return Ok(Shard { index: id, count });
    }
    let min = var("SLURM_ARRAY_TASK_MIN")?
        .ok_or_else(|| format!("--shard {spec}: SLURM_ARRAY_TASK_MIN is not set (give --shard slurm/N or K/N instead)"))?;
    let step = var("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1);
    let from_max = var("SLURM_ARRAY_TASK_MAX")?.map(|max| if max >= min && step > 0 { (max - min) / step + 1 } else { 0 });
    let count = match (var("SLURM_ARRAY_TASK_COUNT")?, from_max) {
        (Some(c), Some(m)) if c != m => {
            return Err(format!(
                "--shard {spec}: the array's count ({c}) and its range {min}..={} step {step} ({m} tasks) disagree: it is not an evenly stepped range; give --shard slurm/N with the array 0..N-1",
                env("SLURM_ARRAY_TASK_MAX").unwrap_or_default()
            ))
        }
        (Some(c), _) => c,
        (None, Some(m)) => m,
        (None, None) => return Err(format!("--shard {spec}: neither SLURM_ARRAY_TASK_COUNT nor SLURM_ARRAY_TASK_MAX is set")),
    };
    if step == 0 || id < min || (id - min) % step != 0 || (id - min) / step >= count {
        return Err(format!(
            "--shard {spec}: SLURM_ARRAY_TASK_ID = {id} is not in the array {min}, {}, … ({count} tasks, step {step})",
            min + step
        ));
    }
    Ok(Shard { index: (id - min) / step, count })
}

/// A word for bash: single-quoted unless it is plainly safe.
pub(crate) fn sh(word: &str) -> String {
    if !word.is_empty() && word.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c)) {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', r"'\''"))
    }
}

/// Seconds as Slurm's D-HH:MM:SS.
pub(crate) fn slurm_time(seconds: f64) -> String {
    let s = seconds.ceil().max(60.0) as u64;
    let minutes = s.div_ceil(60);
    format!("{}-{:02}:{:02}:00", minutes / 1440, (minutes / 60) % 24, minutes % 60)
}

/// Whether `t` is a time limit as Slurm takes it: MINUTES, MM:SS,
/// HH:MM:SS, D-HH, D-HH:MM, D-HH:MM:SS.
pub(crate) fn is_slurm_time(t: &str) -> bool {
    let (days, rest) = match t.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, t),
    };
    let parts: Vec<&str> = rest.split(':').collect();
    let numbers = days.into_iter().chain(parts.iter().copied()).all(|p| !p.is_empty() && p.chars().all(|c| c.is_ascii_digit()));
    numbers && parts.len() <= 3
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn shard(spec: &str, vars: &[(&str, &str)]) -> Result<Shard, String> {
        let env: HashMap<String, String> = vars.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        array_shard(spec, |k| env.get(k).cloned()).map_err(|e| e.to_string())
    }

    #[test]
    fn the_shard_comes_from_the_array_however_it_is_numbered() {
        let at = |k, n| Ok(Shard { index: k, count: n });
        // 0-31
        let base = [("SLURM_ARRAY_TASK_MIN", "0"), ("SLURM_ARRAY_TASK_MAX", "31"), ("SLURM_ARRAY_TASK_COUNT", "32")];
        assert_eq!(shard("slurm", &[&base[..], &[("SLURM_ARRAY_TASK_ID", "7")]].concat()), at(7, 32));
        // 1-32: task 1 is shard 0.
        let one = [("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_MIN", "1"), ("SLURM_ARRAY_TASK_MAX", "32")];
        assert_eq!(shard("slurm", &one), at(0, 32));
        // 10-40:10 (count only from MAX and STEP).
        let step = [
            ("SLURM_ARRAY_TASK_ID", "30"),
            ("SLURM_ARRAY_TASK_MIN", "10"),
            ("SLURM_ARRAY_TASK_MAX", "40"),
            ("SLURM_ARRAY_TASK_STEP", "10"),
        ];
        assert_eq!(shard("slurm", &step), at(2, 4));
        // A resubmitted task alone: --array=7 with slurm/32 keeps shard 7.
        let alone =
            [("SLURM_ARRAY_TASK_ID", "7"), ("SLURM_ARRAY_TASK_MIN", "7"), ("SLURM_ARRAY_TASK_MAX", "7"), ("SLURM_ARRAY_TASK_COUNT", "1")];
        assert_eq!(shard("slurm/32", &alone), at(7, 32));
        assert_eq!(shard("slurm", &alone), at(0, 1), "without N a lone task is a sweep of one shard: why rled slurm writes slurm/N");
    }

    #[test]
    fn a_missing_or_inconsistent_array_is_refused() {
        assert!(shard("slurm", &[]).unwrap_err().contains("SLURM_ARRAY_TASK_ID is not set"));
        assert!(shard("slurm", &[("SLURM_ARRAY_TASK_ID", "3")]).unwrap_err().contains("SLURM_ARRAY_TASK_MIN"));
        assert!(shard("slurm", &[("SLURM_ARRAY_TASK_ID", "x")]).unwrap_err().contains("not a whole number"));
        // A list such as --array=1,3,9: count 3, but 1..=9 is not a stepped range of 3.
        let list =
            [("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_MIN", "1"), ("SLURM_ARRAY_TASK_MAX", "9"), ("SLURM_ARRAY_TASK_COUNT", "3")];
        assert!(shard("slurm", &list).unwrap_err().contains("disagree"));
        let off =
            [("SLURM_ARRAY_TASK_ID", "5"), ("SLURM_ARRAY_TASK_MIN", "0"), ("SLURM_ARRAY_TASK_MAX", "8"), ("SLURM_ARRAY_TASK_STEP", "2")];
        assert!(shard("slurm", &off).unwrap_err().contains("is not in the array"));
        assert!(shard("slurm/4", &[("SLURM_ARRAY_TASK_ID", "4")]).unwrap_err().contains("not one of the 4 shards"));
        assert!(shard("slurm/x", &[("SLURM_ARRAY_TASK_ID", "1")]).unwrap_err().contains("whole number N"));
    }

    #[test]
    fn times_and_words() {
        assert_eq!(slurm_time(59.0), "0-00:01:00");
        assert_eq!(slurm_time(3601.0), "0-01:01:00");
        assert_eq!(slurm_time(86400.0 * 2.0 + 61.0), "2-00:02:00");
        assert_eq!(sh("a/b.arrow"), "a/b.arrow");
        assert_eq!(sh("it's here"), r"'it'\''s here'");
        for t in ["30", "1:00:00", "2-00:00:00", "12:30"] {
            assert!(is_slurm_time(t), "{t}");
        }
        for t in ["1h", "", "1:2:3:4", "-1"] {
            assert!(!is_slurm_time(t), "{t}");
        }
    }
}
