//! What the user reads: PNG plots ([`plot`]), the summary of a single run
//! ([`report`]), the report of a sweep ([`sweep_report`]), of a
//! worst-case search ([`worst_report`]) and of sweeps side by side
//! ([`compare`]), each report also as one
//! self-contained HTML page ([`html`]); all written atomically through
//! [`crate::storage`].

pub(crate) mod chain_report;
pub(crate) mod compare;
pub(crate) mod html;
pub(crate) mod margin_report;
pub(crate) mod plot;
pub(crate) mod report;
pub(crate) mod sweep_report;
pub(crate) mod worst_report;
