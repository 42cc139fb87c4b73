//! The layers of `src/lib.rs`, held to what the code imports.
//!
//! lib.rs states the layer order as its doc list (`//! - [`numeric`] — …`):
//! no module may use one listed after it. The order is read from that list,
//! so that the statement and the check cannot drift apart, and every module
//! lib.rs declares must be in it. Every `crate::…`, `$crate::…` and
//! `super::…` path in `src/**/*.rs` (a `use` tree such as
//! `use crate::{a::X, b}` counts as each of its paths; comments and string
//! literals do not count) is resolved to the module it names, and the test
//! fails, naming the file and line, where
//!
//! - a module uses a layer listed after its own, or
//! - the submodules of one module use each other in a cycle (say
//!   `sim::stats` uses `sim::hypothesis`, which uses `sim::stats`).
//!
//! A path through a re-export counts as the module that re-exports it
//! (`crate::sim::Step` is `sim`'s, though `sim::engine` defines it). The
//! command line (`cli`) is the last layer, so it is checked for cycles
//! among its files; the crate root (its API re-exports) and the binary's
//! `src/main.rs` are not checked. `RLED_LAYERS_SRC` points the check at another source folder (an
//! older checkout, say).

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

/// The top-level modules in the order of lib.rs's doc list.
fn layer_order(lib_rs: &str) -> Vec<String> {
    lib_rs
        .lines()
        .filter_map(|l| l.trim_start().strip_prefix("//! - [`"))
        .filter_map(|rest| rest.split_once("`]").map(|(name, _)| name.to_string()))
        .collect()
}

/// The modules lib.rs declares (`pub mod x;`, `mod x;`).
fn declared_modules(lib_rs: &str) -> Vec<String> {
    lib_rs
        .lines()
        .filter_map(|l| l.trim().strip_prefix("pub mod ").or_else(|| l.trim().strip_prefix("mod ")))
        .filter_map(|rest| rest.strip_suffix(';'))
        .map(|name| name.trim().to_string())
        .collect()
}

#[derive(Clone, Debug, PartialEq)]
enum Token {
    Ident(String),
    /// `::`
    Path,
    Punct(char),
}

/// The tokens of Rust source that matter to paths, each with its line;
/// comments, strings, raw strings, characters and numbers are skipped.
fn tokens(source: &str) -> Vec<(Token, usize)> {
    let c: Vec<char> = source.chars().collect();
    let (mut out, mut i, mut line) = (Vec::new(), 0, 1);
    let at = |i: usize| c.get(i).copied().unwrap_or('\0');
    while i < c.len() {
        let ch = c[i];
        if ch == '\n' {
            line += 1;
            i += 1;
        } else if ch == '/' && at(i + 1) == '/' {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if ch == '/' && at(i + 1) == '*' {
            let mut depth = 0;
            loop {
                if i >= c.len() {
                    break;
                } else if c[i] == '/' && at(i + 1) == '*' {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && at(i + 1) == '/' {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    line += (c[i] == '\n') as usize;
                    i += 1;
                }
            }
        } else if ch == '"' {
            i += 1;
            while i < c.len() && c[i] != '"' {
                if c[i] == '\\' {
                    i += 1;
                }
                line += (at(i) == '\n') as usize;
                i += 1;
            }
            i += 1;
        } else if ch == '\'' {
            // A character ('a', '\n', '{') or a lifetime ('a, 'static).
            if at(i + 1) == '\\' {
                i += 2;
                while i < c.len() && c[i] != '\'' {
                    i += 1;
                }
                i += 1;
            } else if at(i + 2) == '\'' {
                i += 3;
            } else {
                i += 1;
            }
        } else if ch.is_ascii_digit() {
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
        } else if ch.is_alphabetic() || ch == '_' {
            let start = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            let word: String = c[start..i].iter().collect();
            // A raw string: r"…", r#"…"#, br"…".
            if (word == "r" || word == "br") && (at(i) == '"' || at(i) == '#') {
                let mut hashes = 0;
                while at(i) == '#' {
                    hashes += 1;
                    i += 1;
                }
                if at(i) == '"' {
                    i += 1;
                    while i < c.len() && !(c[i] == '"' && (1..=hashes).all(|h| at(i + h) == '#')) {
                        line += (c[i] == '\n') as usize;
                        i += 1;
                    }
                    i += 1 + hashes;
                    continue;
                }
            }
            out.push((Token::Ident(word), line));
        } else if ch == ':' && at(i + 1) == ':' {
            out.push((Token::Path, line));
            i += 2;
        } else {
            if !ch.is_whitespace() {
                out.push((Token::Punct(ch), line));
            }
            i += 1;
        }
    }
    out
}

/// A path used in a file: the module path it starts from (resolved) and its
/// segments, with the line it is on.
#[derive(Clone, Debug)]
struct Use {
    line: usize,
    path: Vec<String>,
}

/// The paths of a `use` tree or an expression path starting at `tokens[i]`
/// (just after a `::`), each prefixed with `prefix`; returns where it ends.
fn path_tree(t: &[(Token, usize)], mut i: usize, prefix: Vec<String>, line: usize, out: &mut Vec<Use>) -> usize {
    let mut path = prefix;
    loop {
        match t.get(i).map(|x| &x.0) {
            Some(Token::Ident(s)) => {
                if s != "self" {
                    path.push(s.clone());
                }
                i += 1;
                if t.get(i).map(|x| &x.0) == Some(&Token::Path) {
                    i += 1;
                    continue;
                }
                out.push(Use { line, path });
                return i;
            }
            Some(Token::Punct('{')) => {
                i += 1;
                loop {
                    match t.get(i).map(|x| &x.0) {
                        None => return i,
                        Some(Token::Punct('}')) => return i + 1,
                        Some(Token::Punct(',')) => i += 1,
                        Some(_) => {
                            let line = t[i].1;
                            let end = path_tree(t, i, path.clone(), line, out);
                            // Skip what follows a path in a group (`as name`).
                            i = end;
                            while let Some(Token::Ident(_)) = t.get(i).map(|x| &x.0) {
                                i += 1;
                            }
                        }
                    }
                }
            }
            _ => {
                out.push(Use { line, path });
                return i;
            }
        }
    }
}

/// Every `crate::`, `$crate::` and `super::` path in `source`, a file of
/// the module `module` (inline `mod x { … }` blocks are followed), resolved
/// from the crate's root.
fn uses(source: &str, module: &[String]) -> Vec<Use> {
    let t = tokens(source);
    let mut out = Vec::new();
    // The inline modules we are in: (brace depth at their `{`, name).
    let (mut inline, mut depth): (Vec<(usize, String)>, usize) = (Vec::new(), 0);
    let mut i = 0;
    while i < t.len() {
        match &t[i].0 {
            Token::Punct('{') => depth += 1,
            Token::Punct('}') => {
                if inline.last().is_some_and(|(d, _)| *d == depth) {
                    inline.pop();
                }
                depth = depth.saturating_sub(1);
            }
            Token::Ident(m) if m == "mod" => {
                if let (Some((Token::Ident(name), _)), Some((Token::Punct('{'), _))) = (t.get(i + 1), t.get(i + 2)) {
                    inline.push((depth + 1, name.clone()));
                }
            }
            Token::Ident(start) if (start == "crate" || start == "super") && t.get(i + 1).map(|x| &x.0) == Some(&Token::Path) => {
                // Only the start of a path (not `a::super`).
                if i > 0 && t[i - 1].0 == Token::Path {
                    i += 1;
                    continue;
                }
                let line = t[i].1;
                let mut base: Vec<String> = if start == "crate" {
                    Vec::new()
                } else {
                    let mut here: Vec<String> = module.to_vec();
                    here.extend(inline.iter().map(|(_, n)| n.clone()));
                    here.pop();
                    here
                };
                i += 2;
                while let Some((Token::Ident(s), _)) = t.get(i) {
                    if s != "super" || t.get(i + 1).map(|x| &x.0) != Some(&Token::Path) {
                        break;
                    }
                    base.pop();
                    i += 2;
                }
                i = path_tree(&t, i, base, line, &mut out);
                continue;
            }
            _ => {}
        }
        i += 1;
    }
    out
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())).flatten().collect();
    entries.sort_by_key(|e| e.path());
    for e in entries {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The module a file under `src` is: `sim/stats.rs` → [sim, stats],
/// `sim/mod.rs` → [sim].
fn module_of(relative: &Path) -> Vec<String> {
    let mut parts: Vec<String> = relative.iter().map(|p| p.to_string_lossy().into_owned()).collect();
    let last = parts.pop().unwrap_or_default();
    let stem = last.strip_suffix(".rs").unwrap_or(&last).to_string();
    if stem != "mod" {
        parts.push(stem);
    }
    parts
}

/// What is wrong with the layers of the crate whose sources are in `src`,
/// one line each, naming the file and line.
fn check(src: &Path) -> Vec<String> {
    let lib_rs = std::fs::read_to_string(src.join("lib.rs")).expect("src/lib.rs");
    let order = layer_order(&lib_rs);
    let mut problems = Vec::new();
    if order.is_empty() {
        problems.push("src/lib.rs: no layer list (`//! - [`module`] — …` lines) in its doc comment".to_string());
    }
    let declared = declared_modules(&lib_rs);
    for m in &declared {
        if !order.contains(m) {
            problems.push(format!("src/lib.rs: the module `{m}` is not in the layer list of the doc comment"));
        }
    }
    for m in &order {
        if !declared.contains(m) {
            problems.push(format!("src/lib.rs: the layer list names `{m}`, which lib.rs does not declare"));
        }
    }
    let rank: HashMap<&str, usize> = order.iter().enumerate().map(|(i, m)| (m.as_str(), i)).collect();
    let mut files = Vec::new();
    rust_files(src, &mut files);
    // Per top-level module: submodule → submodule → where.
    let mut edges: BTreeMap<String, BTreeMap<String, BTreeMap<String, String>>> = BTreeMap::new();
    for file in &files {
        let relative = file.strip_prefix(src).expect("under src");
        let module = module_of(relative);
        let Some(top) = module.first() else { continue };
        // The crate root (its re-exports) and the binary.
        if top == "lib" || top == "main" {
            continue;
        }
        let Some(&mine) = rank.get(top.as_str()) else { continue };
        let source = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        let shown = format!("src/{}", relative.display());
        for u in uses(&source, &module) {
            let Some(used) = u.path.first() else { continue };
            match rank.get(used.as_str()) {
                Some(&theirs) if theirs > mine => problems.push(format!(
                    "{shown}:{}: `{top}` uses `{}`, a layer above it in src/lib.rs's list",
                    u.line,
                    u.path.join("::")
                )),
                Some(_) if used == top && module.len() >= 2 && u.path.len() >= 2 => {
                    let (from, to) = (&module[1], &u.path[1]);
                    let is_submodule = src.join(top).join(format!("{to}.rs")).exists() || src.join(top).join(to).join("mod.rs").exists();
                    if from != to && is_submodule {
                        edges
                            .entry(top.clone())
                            .or_default()
                            .entry(from.clone())
                            .or_default()
                            .entry(to.clone())
                            .or_insert_with(|| format!("{shown}:{}", u.line));
                    }
                }
                _ => {}
            }
        }
    }
    for (top, graph) in &edges {
        let mut reported: BTreeSet<BTreeSet<String>> = BTreeSet::new();
        for (a, targets) in graph {
            for (b, at) in targets {
                // A way back from b to a, breadth first, closes a cycle.
                let mut came_from: HashMap<String, (String, String)> = HashMap::new();
                let mut queue = std::collections::VecDeque::from([b.clone()]);
                let mut found = b == a;
                while let Some(n) = queue.pop_front() {
                    if &n == a {
                        found = true;
                        break;
                    }
                    for (next, where_) in graph.get(&n).into_iter().flatten() {
                        if next != b && !came_from.contains_key(next) {
                            came_from.insert(next.clone(), (n.clone(), where_.clone()));
                            queue.push_back(next.clone());
                        }
                    }
                }
                if !found {
                    continue;
                }
                let mut steps = vec![(a.clone(), b.clone(), at.clone())];
                let mut back = Vec::new();
                let mut n = a.clone();
                while let Some((prev, where_)) = came_from.get(&n) {
                    back.push((prev.clone(), n.clone(), where_.clone()));
                    n = prev.clone();
                }
                back.reverse();
                steps.extend(back);
                let members: BTreeSet<String> = steps.iter().map(|s| s.0.clone()).collect();
                if reported.insert(members) {
                    let chain: Vec<String> =
                        steps.iter().map(|(from, to, where_)| format!("{top}::{from} uses {top}::{to} ({where_})")).collect();
                    problems.push(format!("a cycle in `{top}`: {}", chain.join(", ")));
                }
            }
        }
    }
    problems
}

#[test]
fn every_module_uses_only_the_layers_below_it_and_no_submodules_go_round() {
    let src = std::env::var_os("RLED_LAYERS_SRC").map_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("src"), PathBuf::from);
    let problems = check(&src);
    assert!(problems.is_empty(), "the layers of src/lib.rs are not what the code imports:\n{}", problems.join("\n"));
}

#[test]
fn the_layer_order_is_the_doc_list_of_lib_rs() {
    let lib_rs = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs")).unwrap();
    let order = layer_order(&lib_rs);
    let at = |m: &str| order.iter().position(|x| x == m).unwrap_or_else(|| panic!("{m} is not in {order:?}"));
    assert_eq!(order.first().map(String::as_str), Some("numeric"));
    assert!(at("scenario") < at("storage") && at("storage") < at("montecarlo"), "{order:?}");
    assert!(at("montecarlo") < at("output"), "{order:?}");
}

/// A crate of two layers, `a` below `b`, written to a temporary folder.
fn fake_crate(files: &[(&str, &str)]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rled-layers-{}-{}", std::process::id(), files.len()));
    let _ = std::fs::remove_dir_all(&dir);
    for (path, text) in files {
        let p = dir.join(path);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    }
    dir
}

const LIB: &str = "//! Layers:\n//!\n//! - [`a`] — the bottom;\n//! - [`b`] — above it.\n\npub mod a;\npub mod b;\n";

#[test]
fn an_upward_import_and_a_cycle_of_siblings_are_named_with_their_file_and_line() {
    let src = fake_crate(&[
        ("lib.rs", LIB),
        ("a/mod.rs", "pub mod x;\npub mod y;\n"),
        ("a/x.rs", "use super::y::Y;\npub struct X;\n"),
        // Only line 4's paths count: not the comment, not the strings.
        (
            "a/y.rs",
            "// crate::b::Z is mentioned here\nconst S: &str = \"crate::b::Z\";\nconst R: &str = r#\"super::super::b\"#;\nuse crate::{a::x::X, b::Z};\npub struct Y<'a>(&'a X, char);\n",
        ),
        ("b.rs", "pub struct Z;\nuse crate::a::x::X;\n"),
    ]);
    let problems = check(&src);
    let _ = std::fs::remove_dir_all(&src);
    assert_eq!(problems.len(), 2, "{problems:#?}");
    assert_eq!(problems[0], "src/a/y.rs:4: `a` uses `b::Z`, a layer above it in src/lib.rs's list");
    assert_eq!(problems[1], "a cycle in `a`: a::x uses a::y (src/a/x.rs:1), a::y uses a::x (src/a/y.rs:4)");
}

#[test]
fn super_paths_inline_modules_and_the_list_itself_are_checked() {
    let src = fake_crate(&[
        // `c` is declared but not in the list.
        ("lib.rs", &format!("{LIB}pub mod c;\n")),
        ("a.rs", "mod inner {\n    use super::super::b::Z;\n}\nfn f() -> u8 { let _ = '{'; super::b::g() }\n"),
        ("b.rs", "pub struct Z;\npub fn g() -> u8 { 0 }\n"),
        ("c.rs", ""),
    ]);
    let problems = check(&src);
    let _ = std::fs::remove_dir_all(&src);
    assert_eq!(
        problems,
        [
            "src/lib.rs: the module `c` is not in the layer list of the doc comment",
            "src/a.rs:2: `a` uses `b::Z`, a layer above it in src/lib.rs's list",
            "src/a.rs:4: `a` uses `b::g`, a layer above it in src/lib.rs's list",
        ]
    );
}
