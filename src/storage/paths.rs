//! The file-system rules every output obeys (docs/sweeps.md, "The
//! guarantees"):
//!
//! - an output is a regular file or does not exist: a device, a FIFO, a
//!   socket or a folder is never written to, replaced or removed, even with
//!   `--force` ([`unusable_output`]);
//! - a rename into place replaces nothing unless replacing was asked for,
//!   and then only a regular file ([`rename_into_place`]), so that two
//!   writers of one name can never both "win";
//! - a process renames only the file it wrote ([`Identity`]);
//! - the temporary files of dead processes are removed by the next process
//!   that writes into the same folder ([`remove_stale_temporaries`]).

use std::collections::HashSet;
use std::fs::File;
use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// What a path names, in words, when it is not a regular file (None: a
/// regular file, a symbolic link to one, or nothing).
pub(crate) fn not_a_regular_file(path: &Path) -> Option<&'static str> {
    let meta = path.symlink_metadata().ok()?;
    // A link is judged by what it points to: a rename replaces the link,
    // but the user meant its target.
    let meta = if meta.file_type().is_symlink() { path.metadata().ok()? } else { meta };
    let t = meta.file_type();
    Some(if t.is_file() {
        return None;
    } else if t.is_dir() {
        "folder"
    } else if t.is_char_device() {
        "character device"
    } else if t.is_block_device() {
        "block device"
    } else if t.is_fifo() {
        "FIFO (named pipe)"
    } else if t.is_socket() {
        "socket"
    } else {
        "special file"
    })
}

/// Why `path` cannot be an output at all, whatever `--force` says: it ends
/// with a slash (a folder's name), or it exists and is not a regular file.
pub(crate) fn unusable_output(path: &Path) -> Option<String> {
    let text = path.as_os_str().to_string_lossy();
    if text.ends_with('/') || path.file_name().is_none() {
        return Some("names a folder (it ends with a slash or `..`); give a file name".into());
    }
    not_a_regular_file(path).map(|what| {
        format!("is a {what}, not a regular file: rled writes only regular files, and replaces nothing else, even with --force")
    })
}

/// The (device, inode) of an open file, to tell whether a path still names
/// it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Identity(u64, u64);

impl Identity {
    pub(crate) fn of(file: &File) -> std::io::Result<Identity> {
        let m = file.metadata()?;
        Ok(Identity(m.dev(), m.ino()))
    }

    /// Whether `path` (not followed if a link) names this file now.
    pub(crate) fn is_at(self, path: &Path) -> bool {
        path.symlink_metadata().is_ok_and(|m| Identity(m.dev(), m.ino()) == self)
    }
}

/// `from` renamed to `to`, replacing nothing: fails with `AlreadyExists`
/// when `to` exists, atomically (renameat2 with RENAME_NOREPLACE on Linux;
/// elsewhere, or where the file system does not support it, a hard link
/// then an unlink, which fails the same way; only where hard links are
/// not supported either, a check then a rename).
pub(crate) fn rename_noreplace(from: &Path, to: &Path) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::ffi::OsStrExt;
        let c = |p: &Path| std::ffi::CString::new(p.as_os_str().as_bytes()).map_err(std::io::Error::other);
        let (f, t) = (c(from)?, c(to)?);
        // SAFETY: two NUL-terminated paths relative to the working folder.
        let r = unsafe { libc::renameat2(libc::AT_FDCWD, f.as_ptr(), libc::AT_FDCWD, t.as_ptr(), libc::RENAME_NOREPLACE) };
        if r == 0 {
            return Ok(());
        }
        let e = std::io::Error::last_os_error();
        if !matches!(e.raw_os_error(), Some(libc::EINVAL) | Some(libc::ENOSYS) | Some(libc::ENOTSUP)) {
            return Err(e);
        }
    }
    match std::fs::hard_link(from, to) {
        Ok(()) => std::fs::remove_file(from),
        // A file system with neither (some network and FAT mounts): a
        // check then a rename, which two writers could still race, rather
        // than no output at all.
        Err(e) if matches!(e.raw_os_error(), Some(libc::EPERM) | Some(libc::ENOTSUP) | Some(libc::ENOSYS)) => {
            if to.symlink_metadata().is_ok() {
                return Err(std::io::Error::new(std::io::ErrorKind::AlreadyExists, format!("{} exists", to.display())));
            }
            std::fs::rename(from, to)
        }
        Err(e) => Err(e),
    }
}

/// Puts `from` in place as `to`: without `replace`, only where `to` does
/// not exist; with it, replacing `to` only if it is a regular file.
pub(crate) fn rename_into_place(from: &Path, to: &Path, replace: bool) -> std::io::Result<()> {
    if let Some(why) = unusable_output(to) {
        return Err(std::io::Error::new(std::io::ErrorKind::InvalidInput, why));
    }
    if replace && to.symlink_metadata().is_ok() {
        std::fs::rename(from, to)
    } else {
        rename_noreplace(from, to)
    }
}

/// Whether process `pid` is alive on this machine (EPERM: alive, another
/// user's).
fn alive(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else { return false };
    // SAFETY: kill with signal 0 only checks that the process exists.
    pid > 0 && (unsafe { libc::kill(pid, 0) } == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH))
}

/// The PID in a temporary name `.NAME.tmp-PID`.
fn temporary_pid(name: &str) -> Option<u32> {
    let (_, pid) = name.strip_prefix('.')?.rsplit_once(".tmp-")?;
    if pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

/// Whether another process holds the advisory lock of `path` (a live
/// writer, maybe on another machine of a shared file system).
pub(crate) fn is_locked(path: &Path) -> bool {
    use std::os::fd::AsRawFd;
    let Ok(f) = File::open(path) else { return false };
    // SAFETY: flock on a descriptor we own; it is released when `f` closes.
    unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) != 0 }
}

/// Removes, once per folder per process, the temporary files
/// (`.NAME.tmp-PID`) in `dir` that a process killed before it could clean
/// up left: those whose PID is not alive on this machine and whose lock no
/// process holds (a writer on another machine of a shared folder holds it).
pub(crate) fn remove_stale_temporaries(dir: &Path) {
    static DONE: Mutex<Option<HashSet<PathBuf>>> = Mutex::new(None);
    let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
    {
        let mut done = DONE.lock().unwrap_or_else(|e| e.into_inner());
        if !done.get_or_insert_with(HashSet::new).insert(dir.to_path_buf()) {
            return;
        }
    }
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let me = std::process::id();
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(temporary_pid) else { continue };
        let path = entry.path();
        if pid == me || alive(pid) || is_locked(&path) {
            continue;
        }
        match entry.file_type() {
            Ok(t) if t.is_file() => {
                let _ = std::fs::remove_file(&path);
            }
            // A report's staged plots (`.NAME.tmp-PID/`): only what rled puts there.
            Ok(t) if t.is_dir() => {
                if let Ok(inner) = std::fs::read_dir(&path) {
                    for f in inner.flatten() {
                        if f.file_type().is_ok_and(|t| t.is_file()) {
                            let _ = std::fs::remove_file(f.path());
                        }
                    }
                }
                let _ = std::fs::remove_dir(&path);
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_names_and_their_pids() {
        assert_eq!(temporary_pid(".report.md.tmp-123"), Some(123));
        assert_eq!(temporary_pid(".a.tmp-1.tmp-77"), Some(77));
        for not in ["report.md.tmp-123", ".report.md", ".x.tmp-", ".x.tmp-12a", ".x.partial"] {
            assert_eq!(temporary_pid(not), None, "{not}");
        }
        assert!(alive(std::process::id()));
    }

    #[test]
    fn only_regular_files_or_nothing_are_outputs() {
        let d = std::env::temp_dir().join(format!("rled-paths-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        assert!(unusable_output(&d.join("new.arrow")).is_none());
        std::fs::write(d.join("f"), "x").unwrap();
        assert!(unusable_output(&d.join("f")).is_none());
        assert!(unusable_output(&d).unwrap().contains("folder"));
        assert!(unusable_output(Path::new("sub/")).unwrap().contains("slash"));
        if Path::new("/dev/null").exists() {
            assert!(unusable_output(Path::new("/dev/null")).unwrap().contains("character device"));
        }
        // No-replace: the second rename to one name fails, the first file stays.
        std::fs::write(d.join("a"), "a").unwrap();
        std::fs::write(d.join("b"), "b").unwrap();
        rename_noreplace(&d.join("a"), &d.join("t")).unwrap();
        let e = rename_noreplace(&d.join("b"), &d.join("t")).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::AlreadyExists);
        assert_eq!(std::fs::read_to_string(d.join("t")).unwrap(), "a");
        rename_into_place(&d.join("b"), &d.join("t"), true).unwrap();
        assert_eq!(std::fs::read_to_string(d.join("t")).unwrap(), "b");
        let _ = std::fs::remove_dir_all(&d);
    }
}
