//! What the user reads: Arrow IPC files written atomically ([`io`]), PNG
//! plots ([`plot`]), the summary of a single run ([`report`]) and the report
//! of a sweep ([`sweep_report`]).

pub mod io;
pub mod plot;
pub mod report;
pub mod sweep_report;
