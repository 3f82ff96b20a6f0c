//! No crate of the workspace has a module import cycle. Every crate is found from the root
//! `Cargo.toml` (the root package's `src/` and each `[workspace] members` entry, `dir/*`
//! globs included), so a crate added later is checked without editing this file.
//!
//! Read from the source, per crate: every file under `src/` is a module (`a.rs` and
//! `a/mod.rs` are `a`, `a/b.rs` is `a::b`; `src/bin/` holds separate binary crates and is
//! skipped). Every `crate::…`, `super::…` and `self::…` path in the code (`use` trees with
//! `{…}` groups included), resolved to the longest known module, is an edge. Comments, doc
//! comments, string literals and the items under `#[cfg(test)]` (the `mod tests` blocks)
//! are not code here. The edges are checked level by level: the top-level modules of a
//! crate form a directed acyclic graph, and so do the children of every directory module
//! (an edge between two files is an edge between the two siblings under their deepest
//! common ancestor; an edge to an ancestor is a module using its parent, not a cycle).
//!
//! The root package's layout is also pinned: the leaves — `scenario`, `timeouts` — use no
//! other module; `cli` uses everything and nothing uses it.
//!
//! Known cycles in crates being restructured by others are allowed by name in [`KNOWN`];
//! an entry that no longer occurs fails the test, so the list empties as they are fixed.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Known import cycles, allowed until their fix lands: (package name, cycle as reported,
/// why). Each must still occur, or the test fails with "stale allow-list entry". Only
/// crates whose restructuring is under way elsewhere belong here; empty it as they land.
const KNOWN: &[(&str, &str, &str)] = &[];

/// A module: its path inside its crate (`[]` is the crate root).
type Module = Vec<String>;

/// Module-to-module edges of one crate, one entry per module (file), resolved to modules.
type Graph = BTreeMap<Module, BTreeSet<Module>>;

/// The code of a Rust file as tokens: identifiers, `::`, and single punctuation
/// characters; comments, string and character literals and lifetimes removed.
fn tokens(text: &str) -> Vec<String> {
    let c: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < c.len() {
        let ch = c[i];
        let next = c.get(i + 1).copied();
        if ch == '/' && next == Some('/') {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if ch == '/' && next == Some('*') {
            // Block comments nest.
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if ch == '"' {
            i += 1;
            while i < c.len() && c[i] != '"' {
                i += if c[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
        } else if ch == '\'' {
            // A character literal ('x', '\n', '\u{..}') or a lifetime ('a).
            if next == Some('\\') {
                i += 3;
                while i < c.len() && c[i] != '\'' {
                    i += 1;
                }
                i += 1;
            } else if c.get(i + 2) == Some(&'\'') {
                i += 3;
            } else {
                i += 1;
                while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                    i += 1;
                }
            }
        } else if ch.is_alphabetic() || ch == '_' {
            let s = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            let word: String = c[s..i].iter().collect();
            let hashes = c[i..].iter().take_while(|x| **x == '#').count();
            if matches!(word.as_str(), "r" | "br" | "cr") && c.get(i + hashes) == Some(&'"') {
                // A raw string r"…", r#"…"#: up to a quote followed by as many hashes.
                i += hashes + 1;
                while i < c.len() && !(c[i] == '"' && (1..=hashes).all(|k| c.get(i + k) == Some(&'#'))) {
                    i += 1;
                }
                i += 1 + hashes;
            } else {
                out.push(word);
            }
        } else if ch == ':' && next == Some(':') {
            out.push("::".to_owned());
            i += 2;
        } else if ch.is_whitespace() {
            i += 1;
        } else if ch.is_ascii_digit() {
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_' || c[i] == '.') {
                i += 1;
            }
        } else {
            out.push(ch.to_string());
            i += 1;
        }
    }
    out
}

/// The tokens without the items under `#[cfg(test)]`: the attribute, any further
/// attributes, and the item up to its `;`/`,` or the `}` closing its body.
fn without_test_items(t: &[String]) -> Vec<String> {
    let is = |i: usize, s: &str| t.get(i).is_some_and(|x| x == s);
    let mut out = Vec::new();
    let mut i = 0;
    while i < t.len() {
        let cfg_test = ["#", "[", "cfg", "(", "test", ")", "]"].iter().enumerate().all(|(k, s)| is(i + k, s));
        if !cfg_test {
            out.push(t[i].clone());
            i += 1;
            continue;
        }
        i += 7;
        let mut depth = 0i32;
        while i < t.len() {
            let s = t[i].as_str();
            i += 1;
            match s {
                "(" | "[" | "{" => depth += 1,
                ")" | "]" => depth -= 1,
                "}" => {
                    depth -= 1;
                    if depth == 0 {
                        break;
                    }
                }
                ";" | "," if depth == 0 => break,
                _ => {}
            }
            if depth < 0 {
                break;
            }
        }
    }
    out
}

/// The paths a use tree (or any path) starting at `t[i]` names: `crate::a::b::C`,
/// `super::{b, super::c::D}`, `self::a::*`, each as segments from the crate root, with
/// `crate`, `self` and `super` resolved from `prefix` (at first the module the tree is in;
/// in a `{…}` group the path before it). Returns the index after the tree.
fn use_tree(t: &[String], mut i: usize, prefix: &[String], out: &mut Vec<Vec<String>>) -> usize {
    let mut path = prefix.to_vec();
    let mut first = true;
    loop {
        match t.get(i).map(String::as_str) {
            Some("{") => {
                i += 1;
                loop {
                    match t.get(i).map(String::as_str) {
                        Some("}") => return i + 1,
                        Some(",") => i += 1,
                        None => return i,
                        _ => i = use_tree(t, i, &path, out),
                    }
                }
            }
            Some(s) if is_ident(s) => {
                match s {
                    "crate" if first => path.clear(),
                    "self" => {}
                    "super" => {
                        path.pop();
                    }
                    _ => path.push(s.to_owned()),
                }
                first = false;
                i += 1;
                if t.get(i).is_some_and(|x| x == "::") {
                    i += 1;
                } else {
                    out.push(path);
                    return i;
                }
            }
            // `*`, or the end of the path.
            _ => {
                out.push(path);
                return i;
            }
        }
    }
}

fn is_ident(s: &str) -> bool {
    s.chars().next().is_some_and(|c| c.is_alphabetic() || c == '_')
}

/// The module graph of one crate from its files (path under `src/`, text).
fn module_graph(files: &[(PathBuf, String)]) -> Graph {
    let module_of = |rel: &Path| -> Option<Module> {
        let mut segs: Vec<String> = rel.iter().map(|s| s.to_string_lossy().into_owned()).collect();
        if segs.first().is_some_and(|s| s == "bin") {
            return None;
        }
        let last = segs.pop()?;
        let stem = last.strip_suffix(".rs")?;
        if !(segs.is_empty() && (stem == "lib" || stem == "main") || stem == "mod") {
            segs.push(stem.to_owned());
        }
        Some(segs)
    };
    let modules: BTreeSet<Module> = files.iter().filter_map(|(rel, _)| module_of(rel)).collect();
    let mut g = Graph::new();
    for (rel, text) in files {
        let Some(m) = module_of(rel) else { continue };
        let t = without_test_items(&tokens(text));
        let mut paths = Vec::new();
        let mut i = 0;
        while i < t.len() {
            let starts = matches!(t[i].as_str(), "crate" | "self" | "super")
                && (i == 0 || t[i - 1] != "::")
                && t.get(i + 1).is_some_and(|x| x == "::");
            i = if starts { use_tree(&t, i, &m, &mut paths) } else { i + 1 };
        }
        let deps = g.entry(m.clone()).or_default();
        for p in paths {
            // The longest prefix that is a module: `crate::a::Item` is `a`.
            let target = (0..=p.len()).rev().map(|k| p[..k].to_vec()).find(|q| modules.contains(q)).unwrap_or_default();
            if target != m {
                deps.insert(target);
            }
        }
    }
    g
}

/// The edges among the children of `parent` (a module path): `a → b` when a file at or
/// under `parent::a` uses a module at or under `parent::b`.
fn level(g: &Graph, parent: &[String]) -> BTreeMap<String, BTreeSet<String>> {
    let mut out: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (from, deps) in g {
        if from.len() > parent.len() && from.starts_with(parent) {
            let a = &from[parent.len()];
            let entry = out.entry(a.clone()).or_default();
            for to in deps {
                if to.len() > parent.len() && to.starts_with(parent) && &to[parent.len()] != a {
                    entry.insert(to[parent.len()].clone());
                }
            }
        }
    }
    out
}

/// Every elementary cycle of a small graph, each once, written from its least module:
/// `a → b → a`.
fn cycles_of(g: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    let reach = |s: &String| -> BTreeSet<String> {
        let mut seen = BTreeSet::new();
        let mut todo = vec![s.clone()];
        while let Some(n) = todo.pop() {
            for d in g.get(&n).into_iter().flatten() {
                if seen.insert(d.clone()) {
                    todo.push(d.clone());
                }
            }
        }
        seen
    };
    let reaches: BTreeMap<&String, BTreeSet<String>> = g.keys().map(|k| (k, reach(k))).collect();
    let mut out = Vec::new();
    for s in g.keys() {
        // The strongly connected component of `s`, restricted to modules after it: a cycle
        // is found from its least module only.
        let scc: BTreeSet<&String> =
            reaches[s].iter().filter(|t| *t > s && reaches.get(t).is_some_and(|r| r.contains(s))).collect();
        fn walk<'a>(
            g: &'a BTreeMap<String, BTreeSet<String>>,
            s: &'a String,
            scc: &BTreeSet<&'a String>,
            path: &mut Vec<&'a String>,
            out: &mut Vec<Vec<String>>,
        ) {
            let n = *path.last().expect("a start");
            for d in g.get(n).into_iter().flatten() {
                if d == s {
                    out.push(path.iter().map(|x| x.to_string()).chain([s.clone()]).collect());
                } else if scc.contains(d) && !path.contains(&d) && out.len() < 1000 {
                    path.push(d);
                    walk(g, s, scc, path, out);
                    path.pop();
                }
            }
        }
        walk(g, s, &scc, &mut vec![s], &mut out);
    }
    out
}

/// Every cycle of a crate, at every level, as `a → b → a` with full module paths.
fn cycles(g: &Graph) -> Vec<String> {
    let mut parents: BTreeSet<Module> = BTreeSet::new();
    for m in g.keys() {
        for k in 0..m.len() {
            parents.insert(m[..k].to_vec());
        }
    }
    let mut out = Vec::new();
    for p in parents {
        for c in cycles_of(&level(g, &p)) {
            let named: Vec<String> =
                c.iter().map(|x| p.iter().chain([x]).cloned().collect::<Vec<_>>().join("::")).collect();
            out.push(named.join(" → "));
        }
    }
    out
}

/// The cycles found (package, cycle) against the allow-list: every cycle not in it, and
/// every entry of it not found, as one message each.
fn unexplained(found: &[(String, String)], known: &[(&str, &str, &str)]) -> Vec<String> {
    let mut msgs = Vec::new();
    for (krate, c) in found {
        if !known.iter().any(|(k, kc, _)| k == krate && kc == c) {
            msgs.push(format!("import cycle in crate {krate}: {c}"));
        }
    }
    for (k, kc, why) in known {
        if !found.iter().any(|(krate, c)| krate == k && c == kc) {
            msgs.push(format!(
                "stale allow-list entry: crate {k}: {kc} ({why}) no longer occurs; remove it from KNOWN"
            ));
        }
    }
    msgs
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())).flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

fn manifest(dir: &Path) -> toml::Table {
    let path = dir.join("Cargo.toml");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    toml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Every crate of the workspace: (package name, its directory), the root package first.
fn crates() -> Vec<(String, PathBuf)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let m = manifest(root);
    let mut dirs = vec![root.to_path_buf()];
    let members = m.get("workspace").and_then(|w| w.get("members")).and_then(|v| v.as_array()).expect("members");
    for member in members {
        let member = member.as_str().expect("a member is a path");
        match member.strip_suffix("/*") {
            Some(parent) => {
                let mut subs: Vec<PathBuf> = std::fs::read_dir(root.join(parent))
                    .expect("a member glob's directory")
                    .flatten()
                    .map(|e| e.path())
                    .filter(|p| p.join("Cargo.toml").is_file())
                    .collect();
                subs.sort();
                dirs.extend(subs);
            }
            None => dirs.push(root.join(member)),
        }
    }
    dirs.dedup();
    let out: Vec<(String, PathBuf)> = dirs
        .into_iter()
        .map(|d| {
            let m = manifest(&d);
            let name = m.get("package").and_then(|p| p.get("name")).and_then(|n| n.as_str()).expect("package.name");
            (name.to_owned(), d)
        })
        .collect();
    assert!(out.len() >= 2, "the root package and its members: {out:?}");
    out
}

fn crate_graph(dir: &Path) -> Graph {
    let src = dir.join("src");
    let mut paths = Vec::new();
    rust_files(&src, &mut paths);
    let files: Vec<(PathBuf, String)> = paths
        .into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(&p).expect("read");
            (p.strip_prefix(&src).expect("under src/").to_path_buf(), text)
        })
        .collect();
    module_graph(&files)
}

#[test]
fn no_crate_has_a_module_import_cycle() {
    let mut found = Vec::new();
    for (name, dir) in crates() {
        let g = crate_graph(&dir);
        assert!(!g.is_empty(), "crate {name} ({}): no modules read", dir.display());
        found.extend(cycles(&g).into_iter().map(|c| (name.clone(), c)));
    }
    let msgs = unexplained(&found, KNOWN);
    assert!(msgs.is_empty(), "{}", msgs.join("\n"));
}

#[test]
fn the_root_package_modules_have_no_import_cycle() {
    let g = crate_graph(Path::new(env!("CARGO_MANIFEST_DIR")));
    let top = level(&g, &[]);
    let c = cycles_of(&top);
    assert!(c.is_empty(), "import cycles in the root package: {c:?}");
    assert!(top.values().all(|d| !d.contains("cli")), "nothing uses cli: {top:?}");
    for leaf in ["scenario", "timeouts"] {
        assert!(top[leaf].is_empty(), "{leaf} is a leaf: {:?}", top[leaf]);
    }
}

/// The graph functions on made-up crates: the test above can fail.
#[test]
fn a_synthetic_cycle_is_reported() {
    let files = |fs: &[(&str, &str)]| -> Vec<(PathBuf, String)> {
        fs.iter().map(|(p, t)| (PathBuf::from(p), t.to_string())).collect()
    };
    // Two top-level modules using each other, one through a `use` group, one by a path.
    let g = module_graph(&files(&[
        ("lib.rs", "mod a; mod b; pub use a::X;"),
        ("a.rs", "use crate::{b::Y, c};\npub struct X;"),
        ("b.rs", "pub struct Y;\nfn f() -> crate::a::X { crate::a::X }"),
        ("c.rs", "use crate::a::X; // a leaf? no: c uses a, a uses c\n"),
    ]));
    assert_eq!(cycles(&g), ["a → b → a", "a → c → a"]);
    let found: Vec<(String, String)> = cycles(&g).into_iter().map(|c| ("made-up".to_owned(), c)).collect();
    let msgs = unexplained(&found, &[]);
    assert_eq!(msgs[0], "import cycle in crate made-up: a → b → a");
    assert!(unexplained(&found, &[("made-up", "a → b → a", "26"), ("made-up", "a → c → a", "26")]).is_empty());
    let stale = unexplained(&found[..1], &[("made-up", "a → b → a", "26"), ("made-up", "a → c → a", "26")]);
    assert_eq!(stale.len(), 1);
    assert!(stale[0].starts_with("stale allow-list entry: crate made-up: a → c → a"), "{stale:?}");

    // Siblings inside a directory module, through `super::`; their parent is no cycle.
    let g = module_graph(&files(&[
        ("d/mod.rs", "mod x; mod y; pub use x::T; use crate::e;"),
        ("d/x.rs", "pub struct T; use super::{y::U, super::e::V};"),
        ("d/y.rs", "pub struct U; fn f(_: super::x::T) {} use super::T as _;"),
        ("e.rs", "pub struct V; pub use crate::d::T;"),
    ]));
    assert_eq!(cycles(&g), ["d → e → d", "d::x → d::y → d::x"]);

    // Comments, doc comments, strings and test modules are not code.
    let g = module_graph(&files(&[
        (
            "a.rs",
            r##"//! See [`crate::b`].
/// crate::b::Y
pub const S: &str = "crate::b \" crate::b";
/* crate::b /* nested */ crate::b */
const R: &str = r#"crate::b"#;
fn f<'a>(c: char) -> bool { c == '"' || c == '\'' }
#[cfg(test)]
mod tests {
    use crate::b::Y;
}
"##,
        ),
        ("b.rs", "use crate::a::S;"),
    ]));
    assert_eq!(cycles(&g), Vec::<String>::new());
    assert_eq!(g[&vec!["b".to_owned()]], BTreeSet::from([vec!["a".to_owned()]]));
    assert!(g[&vec!["a".to_owned()]].is_empty(), "{g:?}");

    // Three modules in a ring.
    let g = module_graph(&files(&[
        ("p.rs", "use crate::q::A;"),
        ("q.rs", "use crate::r::B;"),
        ("r.rs", "use crate::p::C;"),
    ]));
    assert_eq!(cycles(&g), ["p → q → r → p"]);
}
