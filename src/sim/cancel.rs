//! Stopping a run from outside the command line: a host program (the
//! Python module, through `crate::cli::embedded`) asks for it, and the
//! loops that run arms look at the request before each piece of work:
//! every block of `super::BLOCK_STEPS` steps of a lane group on the CPU,
//! every GPU submission, every batch of a sweep. A run stops within a
//! block's time: milliseconds.
//!
//! The stop unwinds the stack with a [`Cancelled`] payload, as salsa's
//! `Cancelled::throw` does: the writers' `Drop` removes their temporary
//! files, a checkpoint stays for `--resume`, and the host catches the
//! payload where it started the run. The command line never asks: Ctrl-C
//! there ends the process after its own cleanup (`crate::cli`'s signals).

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// The panic payload of a cancelled run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cancelled;

/// Asks the run in progress to stop.
pub(crate) fn request() {
    REQUESTED.store(true, Ordering::SeqCst);
}

/// Withdraws a request, before the next run starts.
pub(crate) fn reset() {
    REQUESTED.store(false, Ordering::SeqCst);
}

/// Unwinds with [`Cancelled`] if a stop was asked for: one relaxed load
/// when none was. `resume_unwind` does not run the panic hook: nothing is
/// printed.
#[inline]
pub(crate) fn check() {
    if REQUESTED.load(Ordering::Relaxed) {
        stop();
    }
}

#[cold]
#[inline(never)]
fn stop() -> ! {
    std::panic::resume_unwind(Box::new(Cancelled))
}
