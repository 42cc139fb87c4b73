//! A progress line on stderr, redrawn in place by its own thread.

use std::io::Write;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

pub(super) fn format_duration(s: f64) -> String {
    if !s.is_finite() {
        return "?".into();
    }
    let s = s.round() as u64;
    if s >= 86400 {
        format!("{}d{:02}h", s / 86400, s / 3600 % 24)
    } else if s >= 3600 {
        format!("{}h{:02}m", s / 3600, s / 60 % 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

pub(super) struct Progress {
    done: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Progress {
    /// Counts `counter` up to `total` arms; `already` of them were done before (a resume).
    pub(super) fn start(counter: Arc<AtomicU64>, total: u64, already: u64, visible: bool) -> Progress {
        let done = Arc::new(AtomicBool::new(false));
        // Run embedded, the caller draws its own progress from the counter.
        if super::host::keep_progress(&counter, total, already) || !visible {
            return Progress { done, handle: None };
        }
        let flag = done.clone();
        let handle = std::thread::spawn(move || {
            let t0 = Instant::now();
            loop {
                let finished = flag.load(Ordering::Relaxed);
                let now = counter.load(Ordering::Relaxed);
                let n = already + now;
                let rate = now as f64 / t0.elapsed().as_secs_f64().max(1e-9);
                let eta = (total - n.min(total)) as f64 / rate;
                let width = 30;
                let filled = ((n as f64 / total.max(1) as f64) * width as f64) as usize;
                // "\r" returns to the start of the line; the trailing erase
                // clears what a longer earlier line left.
                let _ = write!(
                    std::io::stderr().lock(),
                    "\r[{}{}] {n}/{total} arms  {rate:.1} arms/s  ETA {}\x1b[K",
                    "#".repeat(filled.min(width)),
                    ".".repeat(width - filled.min(width)),
                    format_duration(eta)
                );
                if finished {
                    let _ = writeln!(std::io::stderr().lock());
                    break;
                }
                std::thread::sleep(Duration::from_millis(250));
            }
        });
        Progress { done, handle: Some(handle) }
    }

    pub(super) fn finish(mut self) {
        self.done.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
