//! Ctrl-C, SIGTERM and SIGHUP: files still being written are cleaned up
//! (temporary files removed, checkpoints kept and announced for
//! `--resume`), then the process exits with 128 + the signal number.

use crate::storage::io::{remove_temporary_files, stop_for_interrupt};
use std::sync::atomic::{AtomicI32, Ordering};

/// The write end of the self-pipe the signal handler writes to.
static PIPE: AtomicI32 = AtomicI32::new(-1);

extern "C" fn on_signal(sig: libc::c_int) {
    let byte = sig as u8;
    // SAFETY: write(2) is async-signal-safe; the fd is the pipe's write end.
    unsafe { libc::write(PIPE.load(Ordering::Relaxed), &byte as *const u8 as *const libc::c_void, 1) };
}

/// Installs the handlers; a thread waits on the self-pipe and does the
/// cleanup outside the signal context.
pub(super) fn install() {
    let mut fds = [0 as libc::c_int; 2];
    // SAFETY: pipe(2) into a two-element array.
    if unsafe { libc::pipe(fds.as_mut_ptr()) } != 0 {
        return;
    }
    PIPE.store(fds[1], Ordering::Relaxed);
    for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        // SAFETY: a zeroed sigaction with a handler that only calls write(2).
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as *const () as usize;
            action.sa_flags = libc::SA_RESTART;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(sig, &action, std::ptr::null_mut());
        }
    }
    let read_fd = fds[0];
    std::thread::spawn(move || loop {
        let mut byte = 0u8;
        // SAFETY: read(2) of one byte from the pipe's read end.
        let n = unsafe { libc::read(read_fd, &mut byte as *mut u8 as *mut libc::c_void, 1) };
        if n == 1 {
            interrupted(byte as i32);
        } else if n == 0 {
            return;
        }
    });
}

fn interrupted(sig: i32) -> ! {
    let name = match sig {
        libc::SIGINT => "interrupted",
        libc::SIGTERM => "terminated (SIGTERM)",
        _ => "hung up (SIGHUP)",
    };
    // The arms are counted in each checkpoint, and no batch is written after.
    let (removed, kept) = stop_for_interrupt();
    let mut msg = format!("\nrled: {name}");
    for p in &removed {
        msg.push_str(&format!("; removed the unfinished {}", p.display()));
    }
    for (checkpoint, arms, target) in &kept {
        msg.push_str(&format!(
            "; {arms} arms of {} are saved in {}: the same command with --resume continues from them",
            target.display(),
            checkpoint.display()
        ));
    }
    super::output::error(&msg);
    std::process::exit(128 + sig);
}

/// Removes temporary files without a word (for a closed output pipe).
pub(super) fn cleanup_quietly() {
    let _ = remove_temporary_files();
}
