//! docs/scenarios.md's key tables are generated from the key table of
//! src/scenario/keys.rs: the committed file must be the generated one.

#[test]
fn the_docs_key_tables_are_the_generated_ones() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/scenarios.md");
    let committed = std::fs::read_to_string(path).unwrap();
    let generated = rled::internals::key_tables_in(&committed).unwrap();
    if std::env::var_os("RLED_WRITE_DOCS").is_some() {
        std::fs::write(path, &generated).unwrap();
    }
    assert!(
        committed == generated,
        "docs/scenarios.md's key tables differ from src/scenario/keys.rs: `RLED_WRITE_DOCS=1 cargo test --release --test scenario_docs` writes them"
    );
}
