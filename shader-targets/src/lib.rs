//! Nothing but a home for `tests/translate.rs` (see Cargo.toml).
