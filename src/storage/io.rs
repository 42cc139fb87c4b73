//! Files that are never half-written under their final name.
//!
//! - [`AtomicFile`]: any file (a report, a plot, a trajectory, a merge):
//!   written under a temporary name beside its final one, flushed, fsync'd,
//!   renamed into place, and the folder fsync'd. Dropped unfinished (an
//!   error, a panic) it removes the temporary file; an interrupt handler
//!   removes the ones still open ([`remove_temporary_files`]).
//! - [`Checkpoint`]: the results file of a sweep while it grows. Each batch
//!   is written, flushed and fsync'd before the next one starts, under a
//!   name the sweep can find again (`.NAME.partial`), so that after a crash
//!   (Ctrl-C, SIGKILL, power loss, a lost GPU) `rled sweep --resume` reads
//!   the complete batches back and continues ([`recover`]).
//!
//! The guarantees are stated in `docs/sweeps.md`. The write path can be made
//! to fail on purpose for tests through `RLED_FAULT` ([`fault`]).

pub(crate) use super::integrity::ArrowContents;
use super::integrity::FileWriter;
use arrow_array::{ArrayRef, Float64Array, RecordBatch};
use arrow_schema::{ArrowError, DataType, Field, Schema, SchemaRef};
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use super::paths::{self, Identity};

/// Errors while writing or reading files.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: {source}")]
    Arrow { path: String, source: ArrowError },
    #[error("{path}: {reason}")]
    Invalid { path: String, reason: String },
    /// The output exists and overwriting was not asked for.
    #[error("{path} already exists; choose another output (--out) or pass --force to replace it")]
    Exists { path: String },
}

impl IoError {
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        IoError::Io { path: path.display().to_string(), source }
    }
    pub fn arrow(path: &Path, source: ArrowError) -> Self {
        // An I/O failure under the Arrow writer is an I/O failure.
        match source {
            ArrowError::IoError(_, e) => IoError::io(path, e),
            other => IoError::Arrow { path: path.display().to_string(), source: other },
        }
    }
    pub fn invalid(path: &Path, reason: impl Into<String>) -> Self {
        IoError::Invalid { path: path.display().to_string(), reason: reason.into() }
    }
}

// ------------------------------------------------------------------ faults

/// A test hook: `RLED_FAULT` makes the write path fail on purpose, so that
/// tests can check what a full disk or a failing rename leaves behind.
/// Values: `write@N` (every write fails once N bytes are in a file, as a
/// full disk does), `fsync` (every fsync fails), `rename` (every rename into
/// place fails), `create` (creating a file fails), `panic` (a command
/// panics as it starts: a host program must survive rled's bugs,
/// `crate::cli::embedded`). Its other values (a lost
/// backend, `batch@N` and `task@K`) are `crate::montecarlo::fault`'s. Unset,
/// it costs one check.
pub(crate) mod fault {
    use std::sync::OnceLock;

    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub(crate) enum Fault {
        WriteAt(u64),
        Fsync,
        Rename,
        Create,
        Panic,
    }

    pub(crate) fn current() -> Option<Fault> {
        static FAULT: OnceLock<Option<Fault>> = OnceLock::new();
        *FAULT.get_or_init(|| {
            let v = std::env::var("RLED_FAULT").ok()?;
            match v.as_str() {
                "fsync" => Some(Fault::Fsync),
                "rename" => Some(Fault::Rename),
                "create" => Some(Fault::Create),
                "panic" => Some(Fault::Panic),
                _ => match v.split_once('@') {
                    Some(("write", n)) => n.parse().ok().map(Fault::WriteAt),
                    _ => None,
                },
            }
        })
    }

    pub(crate) fn injected(what: &str) -> std::io::Error {
        std::io::Error::other(format!("{what} failed (injected by RLED_FAULT)"))
    }
}

use fault::Fault;

fn create_file(path: &Path, new: bool) -> std::io::Result<File> {
    if fault::current() == Some(Fault::Create) {
        return Err(fault::injected("create"));
    }
    let mut o = OpenOptions::new();
    o.read(true).write(true);
    if new {
        o.create_new(true);
    } else {
        o.create(true).truncate(true);
    }
    o.open(path)
}

/// A new file at the temporary name `path`, which no other process uses:
/// whatever is there already (a file this process left, or anything
/// planted under its name: a link, a FIFO) is removed, never opened or
/// followed.
fn create_temporary(path: &Path) -> std::io::Result<File> {
    match create_file(path, true) {
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            std::fs::remove_file(path)?;
            create_file(path, true)
        }
        other => other,
    }
}

fn sync(file: &File) -> std::io::Result<()> {
    if fault::current() == Some(Fault::Fsync) {
        return Err(fault::injected("fsync"));
    }
    file.sync_all()
}

/// Renames `from` into place as `to`, replacing nothing unless `replace`,
/// and then only a regular file (see [`paths::rename_into_place`]).
fn rename(from: &Path, to: &Path, replace: bool) -> Result<(), IoError> {
    if fault::current() == Some(Fault::Rename) {
        return Err(IoError::io(to, fault::injected("rename")));
    }
    paths::rename_into_place(from, to, replace).map_err(|e| match e.kind() {
        // Another process put a file there since the output was checked.
        std::io::ErrorKind::AlreadyExists => IoError::Exists { path: to.display().to_string() },
        std::io::ErrorKind::InvalidInput => IoError::invalid(to, e.to_string()),
        _ => IoError::io(to, e),
    })
}

/// fsync of the folder holding `path`, so that a rename into it is durable.
fn sync_folder(path: &Path) -> std::io::Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let d = File::open(dir)?;
    if fault::current() == Some(Fault::Fsync) {
        return Err(fault::injected("fsync"));
    }
    d.sync_all()
}

/// A file that counts what was written to it (and fails where `RLED_FAULT`
/// says a full disk would).
pub(crate) struct Tracked {
    file: File,
    written: u64,
}

impl Write for Tracked {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if let Some(Fault::WriteAt(limit)) = fault::current() {
            if self.written + buf.len() as u64 > limit {
                let room = limit.saturating_sub(self.written) as usize;
                if room == 0 {
                    return Err(std::io::Error::new(std::io::ErrorKind::StorageFull, "no space left (injected by RLED_FAULT)"));
                }
                let n = self.file.write(&buf[..room])?;
                self.written += n as u64;
                return Ok(n);
            }
        }
        let n = self.file.write(buf)?;
        self.written += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

// ---------------------------------------------------------- registry

/// Files being written now: temporary files to remove, checkpoints to
/// announce, when the process is interrupted.
#[derive(Default)]
struct Registry {
    temporary: Vec<PathBuf>,
    /// (checkpoint path, arms in it, the final name)
    checkpoints: Vec<(PathBuf, u64, PathBuf)>,
}

static REGISTRY: Mutex<Registry> = Mutex::new(Registry { temporary: Vec::new(), checkpoints: Vec::new() });

fn registry() -> std::sync::MutexGuard<'static, Registry> {
    REGISTRY.lock().unwrap_or_else(|e| e.into_inner())
}

/// What an interrupted process leaves: every temporary file is removed
/// (returned, those that existed), every checkpoint is kept (returned with
/// its arm count and final name) for `--resume`.
pub(crate) fn remove_temporary_files() -> (Vec<PathBuf>, Vec<(PathBuf, u64, PathBuf)>) {
    let r = registry();
    let removed = r.temporary.iter().filter(|p| std::fs::remove_file(p).is_ok()).cloned().collect();
    (removed, r.checkpoints.clone())
}

/// What an interrupted process leaves, as [`remove_temporary_files`], with
/// each checkpoint's arms counted in the file itself; the registry stays
/// held, so that no batch is written after the count (the caller exits).
pub(crate) fn stop_for_interrupt() -> (Vec<PathBuf>, Vec<(PathBuf, u64, PathBuf)>) {
    let r = registry();
    let mut removed: Vec<PathBuf> = r.temporary.iter().filter(|p| std::fs::remove_file(p).is_ok()).cloned().collect();
    // A checkpoint still under its temporary name (being started) holds
    // nothing yet: removed, as any temporary file.
    let suffix = format!(".tmp-{}", std::process::id());
    let starting = |p: &Path| p.to_string_lossy().ends_with(&suffix);
    for (path, _, _) in r.checkpoints.iter().filter(|c| starting(&c.0)) {
        if std::fs::remove_file(path).is_ok() {
            removed.push(path.clone());
        }
    }
    // A resume's copy, not yet in place: the file it copies is still the
    // checkpoint (see [`recover`]), and is what is announced.
    let copy = |p: &Path, target: &Path| p == sibling(target, ".partial.copy");
    let count = |p: &Path| read_batches(p).map(|b| b.map(|b| b.num_rows() as u64).sum::<u64>());
    let mut kept = Vec::new();
    for (path, arms, target) in r.checkpoints.iter().filter(|c| !starting(&c.0)) {
        if copy(path, target) {
            let _ = std::fs::remove_file(path);
            if let Some(old) = leftover(target) {
                let n = count(&old).unwrap_or(0);
                kept.push((old, n, target.clone()));
            }
        } else {
            kept.push((path.clone(), count(path).unwrap_or(*arms), target.clone()));
        }
    }
    std::mem::forget(r);
    (removed, kept)
}

// ----------------------------------------------------------- names

/// File names longer than this are shortened in temporary names (most file
/// systems allow 255 bytes; a temporary name adds a prefix and a suffix).
const MAX_STEM: usize = 200;

/// `.{name}{suffix}` beside `path`; a long name is replaced by a hash of it,
/// so that a valid output name never yields an invalid temporary one.
fn sibling(path: &Path, suffix: &str) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let stem = if name.len() <= MAX_STEM {
        name
    } else {
        // FNV-1a of the full name: deterministic, so a checkpoint is found again.
        let h = name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3));
        format!("{}…{h:016x}", &name[..name.char_indices().take_while(|(i, _)| *i < 64).last().map_or(0, |(i, c)| i + c.len_utf8())])
    };
    path.with_file_name(format!(".{stem}{suffix}"))
}

/// The temporary name of an [`AtomicFile`] (unique to this process).
pub(crate) fn temporary_path(path: &Path) -> PathBuf {
    sibling(path, &format!(".tmp-{}", std::process::id()))
}

/// Where the checkpoint of the sweep writing `path` lives.
pub(crate) fn checkpoint_path(path: &Path) -> PathBuf {
    sibling(path, ".partial")
}

/// Where the completed batches of a sweep that failed are kept:
/// `NAME.incomplete.arrow` beside `NAME.arrow`.
pub(crate) fn incomplete_path(path: &Path) -> PathBuf {
    path.with_extension("incomplete.arrow")
}

/// Refuses an existing `path` unless `force`, and whatever `force` says a
/// path that is not a regular file (a device, a FIFO, a socket, a folder)
/// or that ends with a slash: `--force` replaces results, nothing else.
pub(crate) fn check_new_output(path: &Path, force: bool) -> Result<(), IoError> {
    if let Some(why) = paths::unusable_output(path) {
        return Err(IoError::invalid(path, why));
    }
    if !force && path.symlink_metadata().is_ok() {
        return Err(IoError::Exists { path: path.display().to_string() });
    }
    Ok(())
}

/// Removes what an earlier run of a sweep left (its checkpoint or its
/// incomplete file), as `--force` asks; refused while a live process holds
/// it, and where another process put a new one in its place meanwhile.
pub(crate) fn remove_leftover(path: &Path) -> Result<(), IoError> {
    let file = File::open(path).map_err(|e| IoError::io(path, e))?;
    let _lock = Lock::take(&file, path).map_err(|_| {
        IoError::invalid(
            path,
            "is being written now by a running rled process (it holds the file's lock): --force never takes a live run's checkpoint; let that run finish, or stop it first",
        )
    })?;
    let identity = Identity::of(&file).map_err(|e| IoError::io(path, e))?;
    if !identity.is_at(path) {
        return Err(IoError::invalid(path, "was replaced by another rled process just now; run the command again"));
    }
    std::fs::remove_file(path).map_err(|e| IoError::io(path, e))
}

/// Whether a live process holds the lock of `path` (a sweep writing its checkpoint).
pub(crate) fn is_locked(path: &Path) -> bool {
    paths::is_locked(path)
}

// ------------------------------------------------------------ AtomicFile

/// A file written under a temporary name and renamed into place when
/// [`AtomicFile::commit`]ted.
pub(crate) struct AtomicFile {
    final_path: PathBuf,
    tmp_path: PathBuf,
    file: Option<BufWriter<Tracked>>,
    /// Whether an existing (regular) file may be replaced.
    replace: bool,
    /// The temporary file, to check at the rename that it is still ours.
    identity: Identity,
    /// Held while the file is written, so that no process (here or on
    /// another machine of a shared folder) takes it for a dead one's; none
    /// where the file system has no locks (the file is new and ours, so
    /// that is the only way taking it fails).
    _lock: Option<Lock>,
}

impl AtomicFile {
    /// Starts `path`; refuses an existing one unless `force`.
    pub(crate) fn create(path: &Path, force: bool) -> Result<AtomicFile, IoError> {
        check_new_output(path, force)?;
        paths::remove_stale_temporaries(path.parent().unwrap_or(Path::new(".")));
        let tmp_path = temporary_path(path);
        let file = create_temporary(&tmp_path).map_err(|e| IoError::io(path, e))?;
        registry().temporary.push(tmp_path.clone());
        let identity = match Identity::of(&file) {
            Ok(id) => id,
            Err(e) => {
                let _ = std::fs::remove_file(&tmp_path);
                registry().temporary.retain(|p| p != &tmp_path);
                return Err(IoError::io(&tmp_path, e));
            }
        };
        let lock = Lock::take(&file, &tmp_path).ok();
        Ok(AtomicFile {
            final_path: path.to_path_buf(),
            tmp_path,
            file: Some(BufWriter::new(Tracked { file, written: 0 })),
            replace: force,
            identity,
            _lock: lock,
        })
    }

    pub(crate) fn path(&self) -> &Path {
        &self.final_path
    }

    fn writer(&mut self) -> &mut BufWriter<Tracked> {
        self.file.as_mut().expect("an uncommitted AtomicFile has its writer")
    }

    /// Flushes, fsyncs, renames into place, fsyncs the folder. On failure
    /// the temporary file is removed.
    pub(crate) fn commit(mut self) -> Result<PathBuf, IoError> {
        let path = self.final_path.clone();
        let w = self.file.take().expect("commit once");
        let put_in_place = (|| {
            let tracked = w.into_inner().map_err(|e| IoError::io(&path, e.into_error()))?;
            sync(&tracked.file).map_err(|e| IoError::io(&path, e))?;
            drop(tracked);
            if !self.identity.is_at(&self.tmp_path) {
                return Err(IoError::invalid(
                    &path,
                    format!(
                        "its temporary file {} was replaced or removed by another process; not putting it in place",
                        self.tmp_path.display()
                    ),
                ));
            }
            rename(&self.tmp_path, &path, self.replace)
        })();
        if let Err(e) = put_in_place {
            if self.identity.is_at(&self.tmp_path) {
                let _ = std::fs::remove_file(&self.tmp_path);
            }
            self.forget();
            return Err(e);
        }
        self.forget();
        sync_folder(&path).map_err(|e| IoError::io(&path, e))?;
        Ok(path)
    }

    /// Flushes and fsyncs what is written so far, so that a later
    /// [`Self::commit`] has only the rename left to fail.
    pub(crate) fn sync(&mut self) -> Result<(), IoError> {
        let path = self.final_path.clone();
        let w = self.writer();
        w.flush().map_err(|e| IoError::io(&path, e))?;
        sync(&w.get_ref().file).map_err(|e| IoError::io(&path, e))
    }

    fn forget(&self) {
        registry().temporary.retain(|p| p != &self.tmp_path);
    }
}

/// Moves the finished file `from` into place as `to` (replacing `to` only
/// with `replace`, and only a regular file), durably.
pub(crate) fn move_into_place(from: &Path, to: &Path, replace: bool) -> Result<(), IoError> {
    rename(from, to, replace)?;
    sync_folder(to).map_err(|e| IoError::io(to, e))
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.writer().write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.writer().flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            // Only our own temporary file is removed.
            if self.identity.is_at(&self.tmp_path) {
                let _ = std::fs::remove_file(&self.tmp_path);
            }
            self.forget();
        }
    }
}

/// Writes `bytes` to `path` atomically (see [`AtomicFile`]).
pub(crate) fn write_atomic(path: &Path, bytes: &[u8], force: bool) -> Result<PathBuf, IoError> {
    let mut f = AtomicFile::create(path, force)?;
    f.write_all(bytes).map_err(|e| IoError::io(path, e))?;
    f.commit()
}

// ------------------------------------------------------- Arrow, atomic

/// An Arrow IPC file written atomically: [`ArrowFileWriter::finish`] writes
/// the footer and commits the [`AtomicFile`].
pub struct ArrowFileWriter {
    writer: FileWriter<AtomicFile>,
}

impl ArrowFileWriter {
    /// Starts an Arrow IPC file of `schema` at `path`, under a temporary name until finished; refuses an existing file unless `force`.
    pub fn create(path: &Path, schema: SchemaRef, force: bool) -> Result<Self, IoError> {
        let file = AtomicFile::create(path, force)?;
        let writer = FileWriter::try_new(file, &schema).map_err(|e| IoError::arrow(path, e))?;
        Ok(Self { writer })
    }

    /// The schema every batch must have.
    pub fn schema(&self) -> &SchemaRef {
        self.writer.schema()
    }

    /// The final path (where [`Self::finish`] puts the file).
    pub fn path(&self) -> &Path {
        self.writer.get_ref().path()
    }

    /// Appends one record batch.
    pub fn write(&mut self, batch: &RecordBatch) -> Result<(), IoError> {
        let path = self.path().to_path_buf();
        self.writer.write(batch).map_err(|e| IoError::arrow(&path, e))
    }

    /// Adds footer metadata (written by [`Self::finish`]).
    pub fn write_metadata(&mut self, key: &str, value: &str) {
        self.writer.write_metadata(key, value);
    }

    /// Writes the footer (a second copy of the schema, with its metadata,
    /// and what [`Self::write_metadata`] added), flushes, fsyncs and renames
    /// into place.
    pub fn finish(self) -> Result<PathBuf, IoError> {
        let path = self.path().to_path_buf();
        let file = self.writer.into_inner().map_err(|e| IoError::arrow(&path, e))?;
        file.commit()
    }
}

/// Writes a table of f64 columns (NaN as null) with `metadata` in the schema
/// (which Arrow repeats in the footer), in one batch, atomically.
pub fn write_f64_table(
    path: &Path,
    names: &[&str],
    columns: &[Vec<f64>],
    metadata: &[(String, String)],
    force: bool,
) -> Result<PathBuf, IoError> {
    let fields: Vec<Field> = names.iter().map(|n| Field::new(*n, DataType::Float64, true)).collect();
    let schema = Arc::new(Schema::new_with_metadata(fields, metadata.iter().cloned().collect()));
    let arrays: Vec<ArrayRef> = columns
        .iter()
        .map(|c| Arc::new(Float64Array::from_iter(c.iter().map(|v| if v.is_nan() { None } else { Some(*v) }))) as ArrayRef)
        .collect();
    let batch = RecordBatch::try_new(schema.clone(), arrays).map_err(|e| IoError::arrow(path, e))?;
    let mut w = ArrowFileWriter::create(path, schema, force)?;
    w.write(&batch)?;
    w.finish()
}

/// The bytes of a file rled is to read: a regular file only. A device, a
/// FIFO, a socket or a folder is refused before it is read (`/dev/zero`
/// would never end, a FIFO would block), and the file is opened without
/// blocking and checked again once open.
pub(crate) fn read_input(path: &Path) -> Result<Vec<u8>, IoError> {
    use std::io::Read;
    use std::os::unix::fs::OpenOptionsExt;
    let not_a_file =
        |what: &str| IoError::invalid(path, format!("is a {what}, not a regular file: rled reads only files (the ones it wrote)"));
    if let Some(what) = paths::not_a_regular_file(path) {
        return Err(not_a_file(what));
    }
    let mut file = OpenOptions::new().read(true).custom_flags(libc::O_NONBLOCK).open(path).map_err(|e| IoError::io(path, e))?;
    if !file.metadata().map_err(|e| IoError::io(path, e))?.is_file() {
        return Err(not_a_file("special file"));
    }
    let mut bytes = Vec::new();
    file.read_to_end(&mut bytes).map_err(|e| IoError::io(path, e))?;
    Ok(bytes)
}

/// Reads every batch of an Arrow IPC file, with its metadata: the schema's,
/// overridden by the footer's where both have a key. Every checksum is
/// checked before anything is decoded ([`super::integrity::read_file`]); a
/// damaged file is an [`IoError::Invalid`] naming what is damaged.
pub fn read_arrow_file(path: &Path) -> Result<ArrowContents, IoError> {
    let bytes = read_input(path)?;
    super::integrity::guarded(|| super::integrity::read_file(bytes))
        .unwrap_or_else(|p| Err(format!("it is damaged: reading it failed ({p})")))
        .map_err(|e| IoError::invalid(path, e))
}

// ------------------------------------------------------------ Checkpoint

/// Holds an exclusive advisory lock on a file while it lives (the lock goes
/// with the descriptor it holds).
struct Lock(#[allow(dead_code)] File);

impl Lock {
    fn take(file: &File, path: &Path) -> Result<Lock, IoError> {
        use std::os::fd::AsRawFd;
        let file = file.try_clone().map_err(|e| IoError::io(path, e))?;
        // SAFETY: flock on a file descriptor we own.
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
            return Err(IoError::invalid(path, "another rled process is writing this sweep (its checkpoint is locked)"));
        }
        Ok(Lock(file))
    }
}

/// The results file of a sweep while it grows: an Arrow IPC file written
/// batch by batch under [`checkpoint_path`], each batch durable on disk
/// (flushed and fsync'd) before [`Checkpoint::write`] returns, then
/// finished (footer, fsync) and renamed into place.
pub struct Checkpoint {
    final_path: PathBuf,
    path: PathBuf,
    writer: Option<FileWriter<Tracked>>,
    /// Bytes of the file that hold complete, durable batches.
    durable: u64,
    rows: u64,
    /// The file this process writes, to check at the rename that `path`
    /// still names it.
    identity: Identity,
    _lock: Lock,
}

impl Checkpoint {
    /// Starts the checkpoint of `final_path` (there must be none: see
    /// [`recover`] for one left by an earlier run).
    ///
    /// The file is started (locked, its schema durable) under a temporary
    /// name and only then renamed, without replacing anything, to its
    /// checkpoint name: a checkpoint is never seen unlocked, so that no
    /// `--force` of another process takes it for a dead run's.
    pub fn create(final_path: &Path, schema: &SchemaRef) -> Result<Checkpoint, IoError> {
        let path = checkpoint_path(final_path);
        paths::remove_stale_temporaries(path.parent().unwrap_or(Path::new(".")));
        let new = temporary_path(&path);
        let file = create_temporary(&new).map_err(|e| IoError::io(&path, e))?;
        // Errors name the checkpoint, not its temporary name.
        let named = |e: IoError| match e {
            IoError::Io { source, .. } => IoError::io(&path, source),
            IoError::Arrow { source, .. } => IoError::arrow(&path, source),
            IoError::Invalid { reason, .. } => IoError::invalid(&path, reason),
            other => other,
        };
        let mut c = Self::start(final_path, new.clone(), file, schema, std::iter::empty()).map_err(named)?;
        // Not a rename into place (RLED_FAULT=rename is for those): the
        // checkpoint becomes visible.
        let placed = paths::rename_noreplace(&new, &path).map_err(|e| match e.kind() {
            std::io::ErrorKind::AlreadyExists => {
                IoError::invalid(&path, "a checkpoint of this sweep exists already (another rled process started it just now)")
            }
            _ => IoError::io(&path, e),
        });
        if let Err(e) = placed.and_then(|()| sync_folder(&path).map_err(|e| IoError::io(&path, e))) {
            c.writer = None;
            c.unregister();
            if c.identity.is_at(&new) {
                let _ = std::fs::remove_file(&new);
            }
            return Err(e);
        }
        c.moved_to(path);
        Ok(c)
    }

    /// The checkpoint's file now has the name `path`.
    fn moved_to(&mut self, path: PathBuf) {
        if let Some(entry) = registry().checkpoints.iter_mut().find(|e| e.0 == self.path) {
            entry.0 = path.clone();
        }
        self.path = path;
    }

    /// Starts `file` at `path` with `batches` already in it (durable when this returns).
    fn start(
        final_path: &Path,
        path: PathBuf,
        file: File,
        schema: &SchemaRef,
        batches: impl Iterator<Item = Result<RecordBatch, IoError>>,
    ) -> Result<Checkpoint, IoError> {
        let lock = Lock::take(&file, &path)?;
        let identity = Identity::of(&file).map_err(|e| IoError::io(&path, e))?;
        let mut c = Checkpoint {
            final_path: final_path.to_path_buf(),
            path: path.clone(),
            writer: None,
            durable: 0,
            rows: 0,
            identity,
            _lock: lock,
        };
        let started = (|| {
            let writer = FileWriter::try_new(Tracked { file, written: 0 }, schema).map_err(|e| IoError::arrow(&path, e))?;
            c.writer = Some(writer);
            c.make_durable()?;
            registry().checkpoints.push((path.clone(), 0, final_path.to_path_buf()));
            for b in batches {
                c.write(&b?)?;
            }
            Ok(())
        })();
        match started {
            Ok(()) => Ok(c),
            Err(e) => {
                // Nothing of this checkpoint is worth keeping yet.
                c.writer = None;
                c.unregister();
                let _ = std::fs::remove_file(&path);
                Err(e)
            }
        }
    }

    /// Where the checkpoint is being written, beside the final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The results file it becomes when finished.
    pub fn final_path(&self) -> &Path {
        &self.final_path
    }

    /// Rows written so far (all durable).
    pub fn rows(&self) -> u64 {
        self.rows
    }

    fn writer(&mut self) -> &mut FileWriter<Tracked> {
        self.writer.as_mut().expect("an unfinished checkpoint has its writer")
    }

    fn make_durable(&mut self) -> Result<(), IoError> {
        let path = self.path.clone();
        let w = self.writer();
        w.flush().map_err(|e| IoError::arrow(&path, e))?;
        sync(&w.get_ref().file).map_err(|e| IoError::io(&path, e))?;
        self.durable = self.writer().get_ref().written;
        Ok(())
    }

    /// Appends a batch and makes it durable. On failure the file is cut
    /// back to its last durable batch, so that it stays a valid checkpoint.
    ///
    /// The registry is held meanwhile: an interrupt, which takes it and
    /// never gives it back, then counts the arms in the file knowing that
    /// no batch is half-way and none comes after.
    pub fn write(&mut self, batch: &RecordBatch) -> Result<(), IoError> {
        let path = self.path.clone();
        let mut registry = registry();
        let result = self.writer().write(batch).map_err(|e| IoError::arrow(&path, e)).and_then(|()| self.make_durable());
        match result {
            Ok(()) => {
                self.rows += batch.num_rows() as u64;
                let rows = self.rows;
                if let Some(entry) = registry.checkpoints.iter_mut().find(|c| c.0 == path) {
                    entry.1 = rows;
                }
                Ok(())
            }
            Err(e) => {
                self.cut_back();
                Err(e)
            }
        }
    }

    /// Truncates the file to its last durable batch (best effort: a later
    /// [`recover`] ignores a torn tail anyway).
    fn cut_back(&mut self) {
        let durable = self.durable;
        if let Some(w) = self.writer.as_mut() {
            let f = &w.get_ref().file;
            let _ = f.set_len(durable).and_then(|()| f.sync_all());
        }
    }

    fn unregister(&self) {
        registry().checkpoints.retain(|c| c.0 != self.path);
    }

    /// Writes `metadata` into the footer, makes the file durable and renames
    /// it to its final name (refusing an existing one unless `force`).
    pub fn finish(mut self, metadata: &[(String, String)], force: bool) -> Result<PathBuf, IoError> {
        let target = self.final_path.clone();
        self.finish_as(&target, metadata, force)
    }

    /// The completed batches of a failed sweep: finished as
    /// `NAME.incomplete.arrow` with `metadata`, or, where that fails too,
    /// kept as the checkpoint for `--resume`. Returns where they are (None
    /// when there were none: then nothing is left behind).
    pub fn abandon(mut self, metadata: &[(String, String)]) -> Option<PathBuf> {
        if self.rows == 0 {
            self.writer = None;
            self.unregister();
            let _ = std::fs::remove_file(&self.path);
            return None;
        }
        let target = incomplete_path(&self.final_path);
        let durable = self.durable;
        let path = self.path.clone();
        match self.finish_as(&target, metadata, true) {
            Ok(p) => Some(p),
            Err(_) => {
                // The footer could not be written (a full disk, say): cut the
                // file back to its batches, a checkpoint `--resume` reads.
                if let Ok(f) = OpenOptions::new().write(true).open(&path) {
                    let _ = f.set_len(durable).and_then(|()| f.sync_all());
                }
                path.exists().then_some(path)
            }
        }
    }

    fn finish_as(&mut self, target: &Path, metadata: &[(String, String)], force: bool) -> Result<PathBuf, IoError> {
        let path = self.path.clone();
        check_new_output(target, force)?;
        let w = self.writer();
        for (k, v) in metadata {
            w.write_metadata(k, v);
        }
        w.finish().map_err(|e| IoError::arrow(&path, e))?;
        sync(&w.get_ref().file).map_err(|e| IoError::io(&path, e))?;
        // Only the file this process wrote goes in place.
        if !self.identity.is_at(&path) {
            return Err(IoError::invalid(
                &path,
                "the checkpoint is no longer the file this run wrote (another process replaced or removed it): its results are not put in place",
            ));
        }
        rename(&path, target, force)?;
        self.writer = None;
        self.unregister();
        sync_folder(target).map_err(|e| IoError::io(target, e))?;
        Ok(target.to_path_buf())
    }
}

impl Drop for Checkpoint {
    /// An unfinished checkpoint stays where it is: its batches are durable,
    /// and `--resume` continues from them.
    fn drop(&mut self) {
        if self.writer.is_some() {
            self.unregister();
        }
    }
}

/// The earlier run of the sweep writing `final_path`, if it left one: its
/// checkpoint, or the `NAME.incomplete.arrow` of a failed run.
pub(crate) fn leftover(final_path: &Path) -> Option<PathBuf> {
    [checkpoint_path(final_path), incomplete_path(final_path)].into_iter().find(|p| p.exists())
}

/// The complete batches of a checkpoint (a torn last batch is ignored) or
/// of an incomplete file, in order, each checksum checked when it is
/// opened ([`read_batches`]).
pub struct Batches {
    pub path: PathBuf,
    pub schema: SchemaRef,
    batches: std::vec::IntoIter<RecordBatch>,
}

impl Iterator for Batches {
    type Item = RecordBatch;
    fn next(&mut self) -> Option<RecordBatch> {
        self.batches.next()
    }
}

/// Opens the batches of a checkpoint or an incomplete file: every complete
/// batch is checked against its checksum ([`super::integrity::read_stream`])
/// here, so that a damaged one is refused (naming it) before any is used.
pub fn read_batches(path: &Path) -> Result<Batches, IoError> {
    let bytes = read_input(path)?;
    let (schema, batches) = super::integrity::guarded(|| super::integrity::read_stream(bytes))
        .unwrap_or_else(|p| Err(format!("it is damaged: reading it failed ({p})")))
        .map_err(|e| IoError::invalid(path, e))?;
    Ok(Batches { path: path.to_path_buf(), schema, batches: batches.into_iter() })
}

/// Continues the sweep of `final_path` from `from` (its checkpoint or its
/// incomplete file): the complete batches are copied into a new checkpoint,
/// each passed by `check` (that it is the run's next batch), and the old
/// file is replaced only once the copy is durable, so that a crash during
/// the copy loses nothing. Returns the checkpoint to go on writing.
pub(crate) fn recover(
    final_path: &Path,
    from: &Path,
    schema: &SchemaRef,
    mut check: impl FnMut(&RecordBatch) -> Result<(), IoError>,
) -> Result<Checkpoint, IoError> {
    let checkpoint = checkpoint_path(final_path);
    paths::remove_stale_temporaries(checkpoint.parent().unwrap_or(Path::new(".")));
    // `from` is locked while it is read, so that two resumes of one sweep
    // cannot both go on.
    let old = File::open(from).map_err(|e| IoError::io(from, e))?;
    let _old_lock = Lock::take(&old, from)?;
    let old_identity = Identity::of(&old).map_err(|e| IoError::io(from, e))?;
    if !old_identity.is_at(from) {
        return Err(IoError::invalid(from, "was replaced by another process while this one opened it; run the command again"));
    }
    let copy = sibling(final_path, ".partial.copy");
    let file = create_temporary(&copy).map_err(|e| IoError::io(&copy, e))?;
    let batches = read_batches(from)?;
    let mut c = Checkpoint::start(final_path, copy.clone(), file, schema, batches.map(|b| check(&b).map(|()| b)))?;
    // The copy replaces the checkpoint it was read from (locked by this
    // process, so still that file), and nothing else.
    let replace = from == checkpoint.as_path() && old_identity.is_at(&checkpoint);
    rename(&copy, &checkpoint, replace)?;
    sync_folder(&checkpoint).map_err(|e| IoError::io(&checkpoint, e))?;
    c.moved_to(checkpoint);
    if from != c.path.as_path() {
        // An incomplete file, now copied into the checkpoint.
        let _ = std::fs::remove_file(from);
    }
    Ok(c)
}
