//! The session a command run inside another program reports to
//! (`super::embedded`): what it would print, its progress counter, its
//! stop. The command line's output and progress (`super::output`,
//! `super::progress`) look here first; nothing here uses the rest of the
//! command line, so that every command module can reach it.

use crate::sim::cancel;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, RwLock};

/// What a command says and how far it has got, shared with the caller.
#[derive(Default)]
pub struct Session {
    stdout: Mutex<String>,
    messages: Mutex<Vec<String>>,
    progress: Mutex<Option<Counter>>,
    /// This session's stop: only its own command sees it, whether it runs
    /// now or still waits for the one before it.
    cancelled: AtomicBool,
}

/// A progress counter, as the command line's progress bar reads it.
struct Counter {
    done: Arc<AtomicU64>,
    total: u64,
    already: u64,
}

impl Session {
    /// A session with nothing said yet.
    pub fn new() -> Arc<Session> {
        Arc::new(Session::default())
    }

    /// Arms done and arms in all, of the sweep or search running now
    /// (None before it has started counting).
    pub fn progress(&self) -> Option<(u64, u64)> {
        let p = self.progress.lock().unwrap_or_else(|e| e.into_inner());
        p.as_ref().map(|c| ((c.already + c.done.load(Ordering::Relaxed)).min(c.total), c.total))
    }

    /// Asks this session's command to stop; `super::embedded::run` then
    /// returns its `Failure::Cancelled`. Another session's command runs on: the
    /// engine's stop (`crate::sim::cancel`) is asked for only while this
    /// session's command is the one running, under the lock that
    /// [`set_active`] takes to start and end it, so that no stop outlives its command.
    pub fn cancel(&self) {
        self.cancelled.store(true, Ordering::SeqCst);
        let active = ACTIVE.read().unwrap_or_else(|e| e.into_inner());
        if active.as_ref().is_some_and(|s| std::ptr::eq(Arc::as_ptr(s), self)) {
            cancel::request();
        }
    }

    /// Whether [`Session::cancel`] was called.
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::SeqCst)
    }

    /// What the command wrote to standard output so far.
    pub fn stdout(&self) -> String {
        self.stdout.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// The lines the command wrote to standard error so far: warnings, notes.
    pub fn messages(&self) -> Vec<String> {
        self.messages.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}

/// The session of the command running now, if one runs embedded.
static ACTIVE: RwLock<Option<Arc<Session>>> = RwLock::new(None);

/// The session output goes to instead of the terminal, if any.
pub(super) fn active() -> Option<Arc<Session>> {
    ACTIVE.read().unwrap_or_else(|e| e.into_inner()).clone()
}

/// Keeps `text` (standard output) for the caller; false when nothing runs embedded.
pub(super) fn keep_stdout(text: &str) -> bool {
    active().map(|s| s.stdout.lock().unwrap_or_else(|e| e.into_inner()).push_str(text)).is_some()
}

/// Keeps one line of standard error for the caller; false when nothing runs embedded.
pub(super) fn keep_message(text: &str) -> bool {
    active().map(|s| s.messages.lock().unwrap_or_else(|e| e.into_inner()).push(text.trim_start_matches('\n').to_string())).is_some()
}

/// Hands a progress counter to the caller; false when nothing runs embedded.
pub(super) fn keep_progress(done: &Arc<AtomicU64>, total: u64, already: u64) -> bool {
    active().map(|s| *s.progress.lock().unwrap_or_else(|e| e.into_inner()) = Some(Counter { done: done.clone(), total, already })).is_some()
}

/// Makes `session` the one the running command reports to (None: the
/// terminal again), with the engine's stop set to the session's own: under
/// the lock [`Session::cancel`] reads it with, so that no stop outlives its
/// command or reaches another's.
pub(super) fn set_active(session: Option<&Arc<Session>>) {
    let mut active = ACTIVE.write().unwrap_or_else(|e| e.into_inner());
    cancel::reset();
    *active = session.cloned();
    // A stop asked for while this command waited for the one before.
    if session.is_some_and(|s| s.cancelled.load(Ordering::SeqCst)) {
        cancel::request();
    }
}
