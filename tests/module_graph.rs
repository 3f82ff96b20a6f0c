//! The layout of the root package has no import cycle: its top-level modules form a
//! directed acyclic graph (the leaves — `scenario`, `metrics`, `timeouts`, `exit` — use no
//! command; `cli` uses everything and nothing uses it). Read from the source: every
//! `crate::<module>` path outside comments and test modules is an edge.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).expect("src/").flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in files {
        let rel = f.strip_prefix(&src).expect("under src/");
        let top = rel.iter().next().expect("a path").to_string_lossy().trim_end_matches(".rs").to_string();
        if top == "lib" || top == "main" {
            continue;
        }
        let text = std::fs::read_to_string(&f).expect("read");
        let code = text.split("#[cfg(test)]").next().unwrap_or("");
        let deps = g.entry(top.clone()).or_default();
        for line in code.lines().filter(|l| !l.trim_start().starts_with("//")) {
            for (i, _) in line.match_indices("crate::") {
                let m: String = line[i + 7..].chars().take_while(|c| c.is_ascii_lowercase() || *c == '_').collect();
                if !m.is_empty() && m != top {
                    deps.insert(m);
                }
            }
        }
    }
    g
}

#[test]
fn the_root_package_modules_have_no_import_cycle() {
    let g = graph();
    // Depth-first search with colours: a grey node reached again is a cycle.
    fn visit<'a>(
        g: &'a BTreeMap<String, BTreeSet<String>>,
        n: &'a str,
        state: &mut BTreeMap<&'a str, u8>,
        path: &mut Vec<&'a str>,
    ) {
        match state.get(n) {
            Some(2) => return,
            Some(1) => panic!("import cycle: {} -> {n}", path.join(" -> ")),
            _ => {}
        }
        state.insert(n, 1);
        path.push(n);
        for d in g.get(n).into_iter().flatten() {
            visit(g, d, state, path);
        }
        path.pop();
        state.insert(n, 2);
    }
    let mut state = BTreeMap::new();
    for n in g.keys() {
        visit(&g, n, &mut state, &mut Vec::new());
    }
    assert!(g.values().all(|d| !d.contains("cli")), "nothing uses cli: {g:?}");
    for leaf in ["scenario", "timeouts"] {
        assert!(g[leaf].is_empty(), "{leaf} is a leaf: {:?}", g[leaf]);
    }
}
