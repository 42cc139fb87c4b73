//! Files that are never half-written and never trusted when read back: the
//! file-system rules every output obeys ([`paths`]), files written
//! atomically, a sweep's checkpoint and its locks ([`io`]), and the Arrow
//! IPC framing with a checksum in every message ([`integrity`]).
//!
//! Below `montecarlo`, which stores its results here, and `output`, which
//! writes its plots and reports through [`io::AtomicFile`]: nothing here
//! knows what a sweep or a report is.

pub(crate) mod integrity;
pub(crate) mod io;
pub(crate) mod paths;
