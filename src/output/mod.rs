//! What the user reads: Arrow IPC files written atomically ([`io`]), PNG
//! plots ([`plot`]) and reports ([`report`]).

pub mod io;
pub mod plot;
pub mod report;
