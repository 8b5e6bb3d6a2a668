//! The layer map of `ARCHITECTURE.md` checked against the code: every `crate::…` / `super::…`
//! path in every library source file (code and tests, comments excluded) may name only its own
//! top-level module or one of a lower layer; the top-level modules form no import circle; and
//! inside a module, sibling submodules form no import circle either (e.g. the distillation
//! pipeline does not import its figures). Reads the files, so the map cannot drift.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The layers of `ARCHITECTURE.md`, bottom first: the backticked names of the second column
/// of the table between `<!-- layers -->` and `<!-- /layers -->`.
fn layer_map(text: &str) -> Vec<(String, Vec<String>)> {
    let start = text
        .find("<!-- layers -->")
        .expect("ARCHITECTURE.md: <!-- layers --> marker");
    let end = text
        .find("<!-- /layers -->")
        .expect("ARCHITECTURE.md: <!-- /layers --> marker");
    let mut layers = Vec::new();
    for line in text[start..end].lines() {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        // | layer | modules | what lives there | may import |
        if cells.len() < 4
            || cells[1].is_empty()
            || cells[1] == "layer"
            || cells[1].starts_with('-')
        {
            continue;
        }
        let modules: Vec<String> = cells[2]
            .split('`')
            .skip(1)
            .step_by(2)
            .map(str::to_string)
            .collect();
        layers.push((cells[1].to_string(), modules));
    }
    layers
}

/// The table's last column (`crate`) per layer name.
fn crate_column(text: &str) -> BTreeMap<String, String> {
    let start = text.find("<!-- layers -->").unwrap();
    let end = text.find("<!-- /layers -->").unwrap();
    let mut out = BTreeMap::new();
    for line in text[start..end].lines() {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        // | layer | modules | what lives there | may import | crate |
        if cells.len() < 6
            || cells[1].is_empty()
            || cells[1] == "layer"
            || cells[1].starts_with('-')
        {
            continue;
        }
        out.insert(cells[1].to_string(), cells[5].trim_matches('`').to_string());
    }
    out
}

/// The workspace's library crates, bottom first: (crate name as Rust spells it, directory, the
/// module its root is when the whole crate is one module). The umbrella crate (`src/`) is last.
const CRATES: &[(&str, &str, Option<&str>)] = &[
    ("shearguard_core", "crates/core", None),
    ("shearguard_link", "crates/link", Some("link")),
    ("shearguard_guidance", "crates/guidance", None),
    ("shearguard_learning", "crates/learning", None),
    ("shearguard_endpoints", "crates/endpoints", None),
    ("shearguard", ".", None),
];

/// The crate (index into [`CRATES`]) a library source file belongs to.
fn crate_of(file: &Path) -> usize {
    CRATES
        .iter()
        .position(|(_, dir, _)| *dir != "." && file.starts_with(root().join(dir)))
        .unwrap_or(CRATES.len() - 1)
}

/// The top-level modules the workspace's library crates declare (`pub mod` in each `lib.rs`;
/// a crate that is one module counts as that module), with the crate each lives in.
fn lib_modules() -> BTreeMap<String, usize> {
    let mut out = BTreeMap::new();
    for (k, (_, dir, whole)) in CRATES.iter().enumerate() {
        if let Some(m) = whole {
            out.insert(m.to_string(), k);
            continue;
        }
        let lib = std::fs::read_to_string(root().join(dir).join("src/lib.rs")).unwrap();
        for m in lib
            .lines()
            .filter_map(|l| l.trim().strip_prefix("pub mod "))
            .map(|m| m.trim_end_matches(';').to_string())
        {
            out.insert(m, k);
        }
    }
    out
}

/// Library source files of every crate (the binaries, `src/main.rs`, `src/cli/` and
/// `crates/endpoints/src/main.rs`, are the top layer; a crate's `lib.rs` only declares modules,
/// except where the whole crate is one module).
fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let whole = CRATES[crate_of(&p)].2.is_some();
        if p.is_dir() {
            if p != root().join("src/cli") {
                sources(&p, out);
            }
        } else if p.extension().is_some_and(|e| e == "rs")
            && p.file_name()
                .is_some_and(|n| n != "main.rs" && (n != "lib.rs" || whole))
        {
            out.push(p);
        }
    }
}

/// Every library source directory (each crate's `src/`).
fn source_dirs() -> Vec<PathBuf> {
    CRATES
        .iter()
        .map(|(_, dir, _)| root().join(dir).join("src"))
        .collect()
}

/// The module path of a source file: `src/a/b.rs` → `[a, b]`, `src/a/mod.rs` → `[a]`; in a
/// crate that is one module (`link`), `crates/link/src/b.rs` → `[link, b]`.
fn module_path(file: &Path) -> Vec<String> {
    let (_, dir, whole) = CRATES[crate_of(file)];
    let rel = file.strip_prefix(root().join(dir).join("src")).unwrap();
    let mut v: Vec<String> = whole.iter().map(|m| m.to_string()).collect();
    v.extend(
        rel.iter()
            .map(|s| s.to_string_lossy().trim_end_matches(".rs").to_string()),
    );
    if v.last().is_some_and(|l| l == "mod" || l == "lib") {
        v.pop();
    }
    v
}

/// The directory (or file stem) a top-level module's submodules live in.
fn module_dir(module: &str) -> PathBuf {
    let mods = lib_modules();
    let (_, dir, whole) = CRATES[mods[module]];
    let src = root().join(dir).join("src");
    if whole.is_some() {
        src
    } else {
        src.join(module)
    }
}

/// The source without comments (`//…` to the end of the line, outside string literals).
fn strip_comments(src: &str) -> String {
    let mut out = String::with_capacity(src.len());
    for line in src.lines() {
        let b = line.as_bytes();
        let mut in_str = false;
        let mut cut = b.len();
        let mut i = 0;
        while i < b.len() {
            match b[i] {
                b'\\' if in_str => i += 1,
                b'"' => in_str = !in_str,
                b'/' if !in_str && b.get(i + 1) == Some(&b'/') => {
                    cut = i;
                    break;
                }
                _ => {}
            }
            i += 1;
        }
        out.push_str(&line[..cut]);
        out.push('\n');
    }
    out
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// Expand the use tree that starts at `s` (just after `crate::` or `super::`) into paths.
fn expand(s: &[char], i: &mut usize, prefix: Vec<String>, out: &mut Vec<Vec<String>>) {
    let mut path = prefix;
    loop {
        while *i < s.len() && s[*i].is_whitespace() {
            *i += 1;
        }
        if *i < s.len() && s[*i] == '{' {
            *i += 1;
            loop {
                while *i < s.len() && (s[*i].is_whitespace() || s[*i] == ',') {
                    *i += 1;
                }
                if *i >= s.len() || s[*i] == '}' {
                    *i += 1;
                    return;
                }
                let at = *i;
                expand(s, i, path.clone(), out);
                if *i == at {
                    // Not a path (stray token): step over it.
                    *i += 1;
                }
            }
        }
        let start = *i;
        while *i < s.len() && is_ident(s[*i]) {
            *i += 1;
        }
        if start == *i {
            // `…::*` (a glob) or the end of the path.
            if s.get(*i) == Some(&'*') {
                *i += 1;
            }
            out.push(path);
            return;
        }
        path.push(s[start..*i].iter().collect());
        if s.get(*i) == Some(&':') && s.get(*i + 1) == Some(&':') {
            *i += 2;
        } else {
            out.push(path);
            return;
        }
    }
}

/// Every absolute module path a source file names through `crate::`, `super::` or another
/// workspace crate's name (`shearguard_core::sim::…` → `sim::…`).
fn referenced_paths(file: &Path) -> Vec<Vec<String>> {
    let text = strip_comments(&std::fs::read_to_string(file).unwrap());
    let s: Vec<char> = text.chars().collect();
    let here = module_path(file);
    let mut out = Vec::new();
    let mut i = 0;
    while i < s.len() {
        let boundary = i == 0 || !is_ident(s[i - 1]);
        let rest = |w: &str| s[i..].iter().take(w.len()).copied().eq(w.chars());
        let named = CRATES
            .iter()
            .filter(|(name, _, _)| *name != "shearguard")
            .find(|(name, _, _)| rest(&format!("{name}::")));
        if boundary && rest("crate::") {
            i += "crate::".len();
            let whole = CRATES[crate_of(file)].2;
            expand(
                &s,
                &mut i,
                whole.iter().map(|m| m.to_string()).collect(),
                &mut out,
            );
        } else if let Some((name, _, whole)) = named.filter(|_| boundary) {
            i += name.len() + 2;
            expand(
                &s,
                &mut i,
                whole.iter().map(|m| m.to_string()).collect(),
                &mut out,
            );
        } else if boundary && rest("super::") {
            // The file's module (`mod.rs`: the directory's; a file: its parent's children).
            let mut base = here.clone();
            while s[i..].iter().take(7).copied().eq("super::".chars()) {
                base.pop();
                i += "super::".len();
            }
            expand(&s, &mut i, base, &mut out);
        } else {
            i += 1;
        }
    }
    out
}

/// A cycle in `graph`, if any (depth-first search).
fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(n.to_string(), 1);
        stack.push(n.to_string());
        for m in g.get(n).into_iter().flatten() {
            match state.get(m.as_str()).copied().unwrap_or(0) {
                1 => {
                    let k = stack.iter().position(|x| x == m).unwrap();
                    let mut c = stack[k..].to_vec();
                    c.push(m.clone());
                    return Some(c);
                }
                0 => {
                    if let Some(c) = visit(m, g, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in graph.keys() {
        if state.get(n.as_str()).copied().unwrap_or(0) == 0 {
            let mut stack = Vec::new();
            if let Some(c) = visit(n, graph, &mut state, &mut stack) {
                return Some(c);
            }
        }
    }
    None
}

struct Code {
    /// (file, top-level module it names) for every cross-module reference.
    refs: Vec<(PathBuf, Vec<String>)>,
    /// The top-level modules and the crate each lives in.
    modules: BTreeMap<String, usize>,
}

fn code() -> Code {
    let mut files = Vec::new();
    for d in source_dirs() {
        sources(&d, &mut files);
    }
    files.sort();
    let mut refs = Vec::new();
    for f in files {
        for p in referenced_paths(&f) {
            refs.push((f.clone(), p));
        }
    }
    Code {
        refs,
        modules: lib_modules(),
    }
}

#[test]
fn every_import_points_down_the_layer_map() {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let layers = layer_map(&text);
    assert!(layers.len() >= 10, "layer table not found: {layers:?}");
    let mut layer_of = BTreeMap::new();
    for (i, (name, mods)) in layers.iter().enumerate() {
        for m in mods {
            if m == "cli" {
                continue;
            }
            let prev = layer_of.insert(m.clone(), (i, name.clone()));
            assert!(prev.is_none(), "ARCHITECTURE.md: `{m}` in two layers");
        }
    }
    let c = code();
    for m in c.modules.keys() {
        assert!(
            layer_of.contains_key(m),
            "a lib.rs declares `{m}`, which ARCHITECTURE.md's layer table does not place"
        );
    }
    for m in layer_of.keys() {
        assert!(
            c.modules.contains_key(m),
            "ARCHITECTURE.md places `{m}`, which no crate's lib.rs declares"
        );
    }
    // The crates follow the layers: a layer lives in one crate, named in the table's last
    // column, and a crate's layers are contiguous and above the crates below it.
    let crate_col = crate_column(&text);
    for (name, mods) in &layers {
        for m in mods.iter().filter(|m| *m != "cli") {
            let k = c.modules[m];
            let want = crate_col.get(name).map(String::as_str);
            let got = CRATES[k].0.replace('_', "-");
            assert_eq!(
                want,
                Some(got.as_str()),
                "ARCHITECTURE.md: layer `{name}` says crate {want:?}, `{m}` lives in `{got}`"
            );
        }
    }
    let order: Vec<usize> = layers
        .iter()
        .flat_map(|(_, mods)| mods.iter().filter(|m| *m != "cli").map(|m| c.modules[m]))
        .collect();
    assert!(
        order.windows(2).all(|w| w[0] <= w[1]),
        "the crates are not in layer order: {order:?}"
    );
    let mut violations = Vec::new();
    for (file, path) in &c.refs {
        let from = &module_path(file)[0];
        let Some(to) = path.first().filter(|t| c.modules.contains_key(*t)) else {
            continue;
        };
        let (lf, nf) = &layer_of[from];
        let (lt, nt) = &layer_of[to];
        if lt > lf {
            violations.push(format!(
                "{}: `{}` — `{from}` ({nf}) imports `{to}` ({nt}), a layer above",
                file.strip_prefix(root()).unwrap().display(),
                path.join("::"),
            ));
        }
    }
    violations.sort();
    violations.dedup();
    assert!(violations.is_empty(), "{}", violations.join("\n"));
}

#[test]
fn no_import_circle_between_top_level_modules() {
    let c = code();
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (file, path) in &c.refs {
        let from = module_path(file)[0].clone();
        if let Some(to) = path
            .first()
            .filter(|t| c.modules.contains_key(*t) && **t != from)
        {
            g.entry(from).or_default().insert(to.clone());
        }
    }
    // The checker sees the circle this refactor removed, were it put back.
    let mut bad = g.clone();
    bad.entry("contract".into())
        .or_default()
        .insert("control".into());
    assert!(find_cycle(&bad).is_some());
    assert_eq!(
        find_cycle(&g),
        None,
        "import circle between top-level modules"
    );
}

#[test]
fn no_import_circle_between_sibling_submodules() {
    let c = code();
    // Per top-level module, the graph of its direct children (`a::b` → `a::c`).
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (file, path) in &c.refs {
        let here = module_path(file);
        if here.len() < 2 || path.len() < 2 || path[0] != here[0] || path[1] == here[1] {
            continue;
        }
        let child = |p: &[String]| format!("{}::{}", p[0], p[1]);
        // Only real submodules (a file or a directory), not items of the parent module.
        let dir = module_dir(&path[0]);
        if dir.join(format!("{}.rs", path[1])).exists() || dir.join(&path[1]).is_dir() {
            g.entry(child(&here)).or_default().insert(child(path));
        }
    }
    assert!(
        g.get("distill::report")
            .is_some_and(|s| s.contains("distill::pipeline") && s.contains("distill::figures")),
        "the checker must see the report writer's imports: {g:?}"
    );
    assert_eq!(
        find_cycle(&g),
        None,
        "import circle between sibling submodules"
    );
}

#[test]
fn the_use_tree_parser_expands_groups_and_resolves_super() {
    let s: Vec<char> = "{a::{b, c::d}, e, f::*}".chars().collect();
    let mut out = Vec::new();
    expand(&s, &mut 0, vec![], &mut out);
    let want: Vec<Vec<String>> = [vec!["a", "b"], vec!["a", "c", "d"], vec!["e"], vec!["f"]]
        .iter()
        .map(|v| v.iter().map(|s| s.to_string()).collect())
        .collect();
    assert_eq!(out, want);
    assert_eq!(
        strip_comments("let u = \"a//b\"; // crate::x\n"),
        "let u = \"a//b\"; \n"
    );
    // `crates/learning/src/distill/pipeline/` names `super::figures` = `distill::figures`.
    let f = root().join("crates/learning/src/distill/report.rs");
    let refs = referenced_paths(&f);
    assert!(
        refs.iter().any(|p| p == &["distill", "figures"]),
        "{refs:?}"
    );
    assert!(
        refs.iter().any(|p| p[..2] == ["eval", "campaign"]),
        "{refs:?}"
    );
}
