//! The workspace's layering rules, checked from its manifests and sources:
//!
//! | rule | how it is checked |
//! | --- | --- |
//! | `common-pure`: `common` names no iceoryx2, no MCAP and no clock | its manifest has no `iceoryx2`, `mcap`, `runtime` (the clock), `nix` or `libc` dependency; its code has no `iceoryx2::`, `mcap::`, `Instant`, `SystemTime`, `UNIX_EPOCH`, `now_ns` or `clock_gettime` |
//! | `iceoryx2-in-link-only`: only `link` names iceoryx2 | no other manifest depends on `iceoryx2`; no other code has `iceoryx2::` or `use iceoryx2` |
//! | `mcap-in-record-only`: only `record` touches MCAP (writing and reading) | only `record`'s manifest depends on `mcap`, except the monitor's `[dev-dependencies]` (its tests fabricate damaged and foreign files); no code outside `record/src`, `record/benches` and `monitor/tests` has `mcap::` |
//! | `plotters-in-charts-only`: only `charts` draws | no manifest but `charts`' depends on `plotters`; no code outside `charts/` has `plotters::` or `use plotters` |
//! | `observe-pure`: `observe` names no process, no clock and no plot | its manifest depends on none of `plotters`, `iceoryx2`, `indicatif`, `pendulum-supervise`, `pendulum-charts`, `pendulum-lab`, `pendulum-live`, `tokio` (a socket is not observe's); its code, each file up to its first `#[cfg(test)]` line (the tests may use clocks and temporary directories), has no `std::process::Command`, `Command::new`, `Instant::now`, `SystemTime::now`, `now_ns(` or `plotters::`; its `tests/` and `benches/` are not checked |
//! | `tools-not-supervise`: the layers point one way, knobs, record < observe, live < supervise, charts < lab, and the tools do not use supervise | no manifest of `knobs`, `record`, `observe`, `live`, `supervise`, `charts` or `lab` depends on one of a higher layer (`knobs`, `record`: 0; `observe`, `live`: 1; `supervise`, `charts`: 2; `lab`: 3), and neither `lab` nor `charts` depends on `pendulum-supervise` (any section) |
//! | `no-dependency-on-monitor`: the monitor is a binary, nothing builds on it | no manifest depends on the package `monitor`; `monitor/` has no `src/lib.rs` and its manifest no `[lib]` |
//! | `no-import-cycle`: no crate's modules use each other in a circle | see below |
//! | `processes-independent`: `plant-proc` and `controller-proc` do not depend on each other | neither manifest names the other in `[dependencies]`, `[dev-dependencies]` or `[build-dependencies]` (also per target) |
//! | `zenoh-in-bridge-only`: only `bridge` names zenoh, the network stack of a run across two hosts (274 crates and minutes of build), and nothing builds on `bridge` | no other manifest depends on `zenoh` or on `pendulum-bridge` (the monitor starts the `bridge` binary); no other code has `zenoh::` or `use zenoh` |
//! | `rigwire-standalone`: `rigwire`, the codec a rig's firmware shares, stands alone and without `std` | its `[dependencies]` are only `crc32fast` and `cobs`, each with `default-features = false` (their `std` feature is their default); its `src/lib.rs` has `#![no_std]`; its code, each file up to its first `#[cfg(test)]` line, has no `std::`, `extern crate std` or `alloc::` (`.ci/run` also builds it and checks that no dependency's `std` or `alloc` feature is on) |
//!
//! Crates are named by their directory; the dependencies by the package they resolve to
//! (`supervise.workspace = true` is `pendulum-supervise`). A manifest rule covers every
//! section (`[dependencies]`, `[dev-dependencies]`, `[build-dependencies]`, also per target)
//! unless it names one.
//!
//! Code means Rust source with its comments (`//` lines and nested `/* */` blocks) removed and
//! the insides of its string, raw string and character literals blanked, strings that span
//! lines included, so that prose about iceoryx2 or clocks in docs, and strings that merely name
//! them, do not count.
//!
//! # Import cycles
//!
//! Modules are files: `src/foo.rs` and `src/foo/mod.rs` are the module `foo`, `src/foo/bar.rs`
//! is `foo::bar`; `src/lib.rs` and `src/main.rs` are the crate's root, and `src/bin/` holds
//! other crates (not followed). A file's code up to its first `#[cfg(test)]` line (tests may
//! use anything) is read for paths: `crate::a::…` (also in `use crate::{a::…, b}` trees, over
//! lines) and `super::x::…`, resolved from the file's module (an inline `mod m { … }` counts as
//! a level). A `mod x;` declaration is not an edge; only uses are. A path counts where it
//! leaves the using file's module: between two top-level modules (`sweep::maps` using
//! `crate::tune::…` is `sweep -> tune`), or between two sibling files of one folder module
//! (`sweep::maps` using `super::output::…` is `sweep::maps -> sweep::output`). A use of a
//! parent or a child is never an edge, nor a path to an item of the root (`crate::Thing`).
//! Each crate's graph is searched depth first (colour marking); each back edge closes one
//! cycle, reported once as `crate-name: a -> b -> c -> a`, starting at its smallest module.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// One broken rule.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Violation {
    /// Which rule: `common-pure`, `iceoryx2-in-link-only`, `mcap-in-record-only`,
    /// `plotters-in-charts-only`, `observe-pure`, `tools-not-supervise`, `no-dependency-on-monitor`, `no-import-cycle`,
    /// `processes-independent`, `rigwire-standalone`, `zenoh-in-bridge-only`.
    pub rule: &'static str,
    /// Where and what.
    pub detail: String,
}

/// A workspace member: its directory (relative to the root) and its manifest.
struct Member {
    dir: String,
    package: String,
    manifest: toml::Table,
}

fn read_toml(path: &Path) -> Result<toml::Table, String> {
    let text =
        std::fs::read_to_string(path).map_err(|e| format!("reading {}: {e}", path.display()))?;
    text.parse()
        .map_err(|e| format!("parsing {}: {e}", path.display()))
}

fn members(root: &Path) -> Result<Vec<Member>, String> {
    let ws = read_toml(&root.join("Cargo.toml"))?;
    let dirs = ws
        .get("workspace")
        .and_then(|w| w.get("members"))
        .and_then(toml::Value::as_array)
        .ok_or("the root manifest has no [workspace] members")?;
    dirs.iter()
        .filter_map(toml::Value::as_str)
        .map(|d| {
            let manifest = read_toml(&root.join(d).join("Cargo.toml"))?;
            let package = manifest
                .get("package")
                .and_then(|p| p.get("name"))
                .and_then(toml::Value::as_str)
                .unwrap_or(d)
                .to_owned();
            Ok(Member {
                dir: d.to_owned(),
                package,
                manifest,
            })
        })
        .collect()
}

/// The workspace's `[workspace.dependencies]`: key -> package name (`common` ->
/// `pendulum-common`).
fn workspace_packages(root: &Path) -> Result<BTreeMap<String, String>, String> {
    let ws = read_toml(&root.join("Cargo.toml"))?;
    let mut out = BTreeMap::new();
    if let Some(deps) = ws
        .get("workspace")
        .and_then(|w| w.get("dependencies"))
        .and_then(toml::Value::as_table)
    {
        for (k, v) in deps {
            let pkg = v.get("package").and_then(toml::Value::as_str).unwrap_or(k);
            out.insert(k.clone(), pkg.to_owned());
        }
    }
    Ok(out)
}

/// Every dependency of a manifest, all sections (also `[target.*.…]`), as
/// `(section, package name)`.
fn dependencies(m: &toml::Table, ws: &BTreeMap<String, String>) -> Vec<(String, String)> {
    const SECTIONS: [&str; 3] = ["dependencies", "dev-dependencies", "build-dependencies"];
    let mut tables: Vec<(String, &toml::Table)> = SECTIONS
        .iter()
        .filter_map(|s| m.get(*s)?.as_table().map(|t| ((*s).to_owned(), t)))
        .collect();
    if let Some(targets) = m.get("target").and_then(toml::Value::as_table) {
        for (cfg, t) in targets {
            for s in SECTIONS {
                if let Some(t) = t.get(s).and_then(toml::Value::as_table) {
                    tables.push((format!("target.{cfg}.{s}"), t));
                }
            }
        }
    }
    let mut out = Vec::new();
    for (section, t) in tables {
        for (key, v) in t {
            let pkg = match v.get("package").and_then(toml::Value::as_str) {
                Some(p) => p.to_owned(),
                None if v.get("workspace").and_then(toml::Value::as_bool) == Some(true) => {
                    ws.get(key).cloned().unwrap_or_else(|| key.clone())
                }
                None => key.clone(),
            };
            out.push((section.clone(), pkg));
        }
    }
    out
}

/// Every `.rs` file under `dir`.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            if p.file_name().is_some_and(|n| n == "target") {
                continue;
            }
            out.extend(rust_files(&p));
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out.sort();
    out
}

/// Skips a string literal's body from just after its opening quote (`c[i]`); returns the
/// index after its closing quote (and `hashes` `#`s, for a raw string), pushing only the
/// newlines inside it.
fn skip_string(c: &[char], mut i: usize, raw: bool, hashes: usize, out: &mut String) -> usize {
    while i < c.len() {
        match c[i] {
            '\\' if !raw => {
                if c.get(i + 1) == Some(&'\n') {
                    out.push('\n');
                }
                i += 2;
            }
            '"' if (1..=hashes).all(|h| c.get(i + h) == Some(&'#')) => {
                out.push('"');
                return i + 1 + hashes;
            }
            '\n' => {
                out.push('\n');
                i += 1;
            }
            _ => i += 1,
        }
    }
    i
}

/// The code of a Rust source: comments removed and the insides of string and character
/// literals blanked (`"..."` becomes `""`, `'x'` becomes `' '`), newlines kept so that line
/// numbers hold.
fn code_text(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let ident = |ch: char| ch.is_alphanumeric() || ch == '_';
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < c.len() {
        let ch = c[i];
        let next = c.get(i + 1).copied();
        let after_ident = i > 0 && ident(c[i - 1]);
        // A raw string: r"…", r#"…"#, br"…".
        let raw = (!after_ident && (ch == 'r' || (ch == 'b' && next == Some('r')))).then(|| {
            let mut j = i + if ch == 'b' { 2 } else { 1 };
            let start = j;
            while c.get(j) == Some(&'#') {
                j += 1;
            }
            (c.get(j) == Some(&'"')).then_some((j, j - start))
        });
        if let Some(Some((quote, hashes))) = raw {
            out.push('"');
            i = skip_string(&c, quote + 1, true, hashes, &mut out);
        } else if ch == '/' && next == Some('/') {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if ch == '/' && next == Some('*') {
            let mut depth = 0usize;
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
                    if c[i] == '\n' {
                        out.push('\n');
                    }
                    i += 1;
                }
            }
        } else if ch == '"' {
            out.push('"');
            i = skip_string(&c, i + 1, false, 0, &mut out);
        } else if ch == '\'' && next == Some('\\') {
            // An escaped character: '\n', '\'', '\u{…}'.
            out.push_str("' '");
            i += 3;
            while i < c.len() && c[i] != '\'' {
                i += 1;
            }
            i += 1;
        } else if ch == '\'' && c.get(i + 2) == Some(&'\'') && next != Some('\n') {
            out.push_str("' '");
            i += 3;
        } else {
            // Also a lifetime's quote.
            out.push(ch);
            i += 1;
        }
    }
    out
}

/// The code of a source file, line by line and numbered from 1 (see [`code_text`]), blank
/// lines left out.
fn code_lines(path: &Path) -> Vec<(usize, String)> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    code_text(&text)
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.to_owned()))
        .filter(|(_, l)| !l.trim().is_empty())
        .collect()
}

/// The lines before the first `#[cfg(test)]` line: the file without its tests.
fn before_tests(lines: Vec<(usize, String)>) -> Vec<(usize, String)> {
    lines
        .into_iter()
        .take_while(|(_, l)| !l.trim_start().starts_with("#[cfg(test)]"))
        .collect()
}

/// Every line of `files` that has one of `needles`, as `path:line: 'needle' in `code``; with
/// `without_tests`, each file only up to its first `#[cfg(test)]` line.
fn find(files: &[PathBuf], root: &Path, needles: &[&str], without_tests: bool) -> Vec<String> {
    let mut hits = Vec::new();
    for f in files {
        let mut lines = code_lines(f);
        if without_tests {
            lines = before_tests(lines);
        }
        for (n, line) in lines {
            if let Some(needle) = needles.iter().find(|x| line.contains(**x)) {
                let rel = f.strip_prefix(root).unwrap_or(f);
                hits.push(format!(
                    "{}:{n}: '{needle}' in `{}`",
                    rel.display(),
                    line.trim()
                ));
            }
        }
    }
    hits
}

/// A file's module from its path under `src/`: `[]` for the root (`lib.rs`, `main.rs`),
/// `["foo"]` for `foo.rs` and `foo/mod.rs`, `["foo", "bar"]` for `foo/bar.rs`; `None` under
/// `bin/` (other crates).
fn module_of(rel: &Path) -> Option<Vec<String>> {
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let file = parts.pop()?;
    if parts.first().is_some_and(|p| p == "bin") {
        return None;
    }
    let stem = file.strip_suffix(".rs")?;
    match stem {
        "mod" => {}
        "lib" | "main" if parts.is_empty() => {}
        _ => parts.push(stem.to_owned()),
    }
    Some(parts)
}

/// A token of code: an identifier (or keyword, or number), `::`, or one other character.
fn tokens(lines: &[(usize, String)]) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (n, line) in lines {
        let c: Vec<char> = line.chars().collect();
        let mut i = 0;
        while i < c.len() {
            if c[i].is_alphanumeric() || c[i] == '_' {
                let start = i;
                while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                    i += 1;
                }
                out.push((*n, c[start..i].iter().collect()));
            } else if c[i] == ':' && c.get(i + 1) == Some(&':') {
                out.push((*n, "::".to_owned()));
                i += 2;
            } else {
                if !c[i].is_whitespace() {
                    out.push((*n, c[i].to_string()));
                }
                i += 1;
            }
        }
    }
    out
}

fn is_ident(t: &str) -> bool {
    t.chars()
        .next()
        .is_some_and(|c| c.is_alphabetic() || c == '_')
}

/// The paths of a use tree (or a plain path) starting at `t[i]`, each prefixed by `base`:
/// `a::b::{c, d::e as f, self}` gives `base::a::b::c`, `base::a::b::d::e` and `base::a::b`.
/// Returns the index after the tree.
fn use_tree(
    t: &[(usize, String)],
    mut i: usize,
    base: Vec<String>,
    out: &mut Vec<Vec<String>>,
) -> usize {
    let tok = |i: usize| t.get(i).map_or("", |(_, s)| s.as_str());
    let mut path = base;
    loop {
        match tok(i) {
            "{" => {
                i += 1;
                while !matches!(tok(i), "}" | "") {
                    i = use_tree(t, i, path.clone(), out);
                    if tok(i) == "," {
                        i += 1;
                    } else if tok(i) != "}" {
                        break;
                    }
                }
                return i + 1;
            }
            s if is_ident(s) && s != "as" => {
                if s != "self" {
                    path.push(s.to_owned());
                }
                i += 1;
                if tok(i) == "::" {
                    i += 1;
                    continue;
                }
                out.push(path);
                if tok(i) == "as" {
                    i += 2;
                }
                return i;
            }
            _ => {
                out.push(path);
                return i;
            }
        }
    }
}

/// Every `crate::…` and `super::…` path of a file whose module is `module`, resolved to a
/// path from the crate's root, with its line.
fn module_paths(lines: &[(usize, String)], module: &[String]) -> Vec<(usize, Vec<String>)> {
    let t = tokens(lines);
    let tok = |i: usize| t.get(i).map_or("", |(_, s)| s.as_str());
    let mut out = Vec::new();
    // The inline modules (`mod m { … }`) open at this point, with the brace depth inside each.
    let mut inline: Vec<(String, usize)> = Vec::new();
    let mut depth = 0usize;
    let mut pending: Option<String> = None;
    for i in 0..t.len() {
        let starts = (i == 0 || tok(i - 1) != "::") && tok(i + 1) == "::";
        match tok(i) {
            "{" => {
                depth += 1;
                if let Some(name) = pending.take() {
                    inline.push((name, depth));
                }
            }
            "}" => {
                if inline.last().is_some_and(|(_, d)| *d == depth) {
                    inline.pop();
                }
                depth = depth.saturating_sub(1);
            }
            "mod" if is_ident(tok(i + 1)) && tok(i + 2) == "{" => {
                pending = Some(tok(i + 1).to_owned());
            }
            "crate" if starts => {
                let mut paths = Vec::new();
                use_tree(&t, i + 2, Vec::new(), &mut paths);
                out.extend(paths.into_iter().map(|p| (t[i].0, p)));
            }
            "super" if starts => {
                let mut here: Vec<String> = module.to_vec();
                here.extend(inline.iter().map(|(m, _)| m.clone()));
                let mut j = i;
                while tok(j) == "super" && tok(j + 1) == "::" {
                    if here.pop().is_none() {
                        break;
                    }
                    j += 2;
                }
                if tok(j) != "super" {
                    let mut paths = Vec::new();
                    use_tree(&t, j, here, &mut paths);
                    out.extend(paths.into_iter().map(|p| (t[i].0, p)));
                }
            }
            _ => {}
        }
    }
    out
}

/// The import graph of a crate (its `src/`): module -> modules it uses (`sweep::maps` ->
/// `sweep::output`), see the module's doc.
fn import_graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let files: Vec<(Vec<String>, PathBuf)> = rust_files(src)
        .into_iter()
        .filter_map(|f| Some((module_of(f.strip_prefix(src).ok()?)?, f)))
        .collect();
    let known: BTreeSet<&[String]> = files.iter().map(|(m, _)| m.as_slice()).collect();
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (module, f) in &files {
        let lines = before_tests(code_lines(f));
        for (_, path) in module_paths(&lines, module) {
            // Where the path leaves the module: both sides children of one folder.
            let k = module.iter().zip(&path).take_while(|(a, b)| a == b).count();
            if k >= module.len() || k >= path.len() {
                continue; // itself, a child, or a parent
            }
            let from = &module[..=k];
            let to = &path[..=k];
            if known.contains(from) && known.contains(to) {
                graph
                    .entry(from.join("::"))
                    .or_default()
                    .insert(to.join("::"));
            }
        }
    }
    graph
}

/// The cycles of `graph` that a depth-first search closes (one per back edge), each as its
/// modules from the smallest, the first repeated at the end.
fn cycles(graph: &BTreeMap<String, BTreeSet<String>>) -> BTreeSet<Vec<String>> {
    #[derive(Clone, Copy, PartialEq)]
    enum Colour {
        Grey,
        Black,
    }
    fn visit<'a>(
        n: &'a str,
        graph: &'a BTreeMap<String, BTreeSet<String>>,
        colour: &mut BTreeMap<&'a str, Colour>,
        stack: &mut Vec<&'a str>,
        out: &mut BTreeSet<Vec<String>>,
    ) {
        colour.insert(n, Colour::Grey);
        stack.push(n);
        for m in graph.get(n).into_iter().flatten() {
            match colour.get(m.as_str()) {
                None => visit(m, graph, colour, stack, out),
                Some(Colour::Grey) => {
                    let at = stack.iter().position(|s| s == m).unwrap_or(0);
                    let mut cycle: Vec<String> =
                        stack[at..].iter().map(|s| (*s).to_owned()).collect();
                    let smallest = (0..cycle.len()).min_by_key(|&i| &cycle[i]).unwrap_or(0);
                    cycle.rotate_left(smallest);
                    cycle.push(cycle[0].clone());
                    out.insert(cycle);
                }
                Some(Colour::Black) => {}
            }
        }
        stack.pop();
        colour.insert(n, Colour::Black);
    }
    let mut colour = BTreeMap::new();
    let mut out = BTreeSet::new();
    for n in graph.keys() {
        if !colour.contains_key(n.as_str()) {
            visit(n, graph, &mut colour, &mut Vec::new(), &mut out);
        }
    }
    out
}

/// A member as the rules see it.
struct Crate<'a> {
    root: &'a Path,
    member: &'a Member,
    /// Every dependency, as `(section, package)`.
    deps: Vec<(String, String)>,
    /// Every `.rs` file under its directory.
    files: Vec<PathBuf>,
}

/// The broken rules found, as `(rule, detail)`.
type Found = Vec<(&'static str, String)>;

impl Crate<'_> {
    fn is(&self, dir: &str) -> bool {
        self.member.dir == dir
    }

    /// `package [section] depends on d`.
    fn depends(&self, d: &str, section: &str) -> String {
        format!("{} [{section}] depends on {d}", self.member.package)
    }

    /// Its files outside the folders `dirs` (relative to the root).
    fn files_outside(&self, dirs: &[&str]) -> Vec<PathBuf> {
        self.files
            .iter()
            .filter(|f| {
                let rel = f.strip_prefix(self.root).unwrap_or(f);
                !dirs.iter().any(|d| rel.starts_with(d))
            })
            .cloned()
            .collect()
    }

    /// A violation of `rule` for each dependency on one of `packages`.
    fn banned_dependencies(&self, rule: &'static str, packages: &[&str], out: &mut Found) {
        for (section, d) in &self.deps {
            if packages.contains(&d.as_str()) {
                out.push((rule, self.depends(d, section)));
            }
        }
    }
}

/// `common-pure`.
fn common_pure(c: &Crate, out: &mut Found) {
    if !c.is("common") {
        return;
    }
    for (section, d) in &c.deps {
        if ["iceoryx2", "mcap", "hil-runtime", "nix", "libc"].contains(&d.as_str()) {
            out.push(("common-pure", format!("common [{section}] depends on {d}")));
        }
    }
    let needles = [
        "iceoryx2",
        "mcap::",
        "Instant",
        "SystemTime",
        "UNIX_EPOCH",
        "now_ns",
        "clock_gettime",
    ];
    for hit in find(&c.files, c.root, &needles, false) {
        out.push(("common-pure", hit));
    }
}

/// A rule that only the crate `owner` names `package`: no other manifest depends on it, and no
/// other crate's code has `package::` or `use package`.
fn only_in(c: &Crate, rule: &'static str, owner: &str, package: &str, out: &mut Found) {
    if c.is(owner) {
        return;
    }
    c.banned_dependencies(rule, &[package], out);
    let needles = [format!("{package}::"), format!("use {package}")];
    let needles: Vec<&str> = needles.iter().map(String::as_str).collect();
    for hit in find(&c.files, c.root, &needles, false) {
        out.push((rule, hit));
    }
}

/// `iceoryx2-in-link-only`.
fn iceoryx2_in_link_only(c: &Crate, out: &mut Found) {
    only_in(c, "iceoryx2-in-link-only", "link", "iceoryx2", out);
}

/// `zenoh-in-bridge-only`.
fn zenoh_in_bridge_only(c: &Crate, out: &mut Found) {
    const RULE: &str = "zenoh-in-bridge-only";
    only_in(c, RULE, "bridge", "zenoh", out);
    if !c.is("bridge") {
        c.banned_dependencies(RULE, &["pendulum-bridge"], out);
    }
}

/// `mcap-in-record-only`.
fn mcap_in_record_only(c: &Crate, out: &mut Found) {
    // The monitor's tests fabricate damaged and foreign files, which our writer cannot make.
    for (section, d) in &c.deps {
        let tests_of_monitor = c.is("monitor") && section.ends_with("dev-dependencies");
        if d == "mcap" && !c.is("record") && !tests_of_monitor {
            out.push(("mcap-in-record-only", c.depends(d, section)));
        }
    }
    // Record's benches measure the mcap crate's writer with the recording's options against
    // others.
    let outside = c.files_outside(&["record/src", "record/benches", "monitor/tests"]);
    for hit in find(&outside, c.root, &["mcap::"], false) {
        out.push(("mcap-in-record-only", hit));
    }
}

/// `plotters-in-charts-only`.
fn plotters_in_charts_only(c: &Crate, out: &mut Found) {
    only_in(c, "plotters-in-charts-only", "charts", "plotters", out);
}

/// `observe-pure`.
fn observe_pure(c: &Crate, out: &mut Found) {
    if !c.is("observe") {
        return;
    }
    let banned = [
        "plotters",
        "iceoryx2",
        "indicatif",
        "pendulum-supervise",
        "pendulum-charts",
        "pendulum-lab",
        "pendulum-live",
        "tokio",
    ];
    c.banned_dependencies("observe-pure", &banned, out);
    let needles = [
        "std::process::Command",
        "Command::new",
        "Instant::now",
        "SystemTime::now",
        "now_ns(",
        "plotters::",
    ];
    let library = c.files_outside(&["observe/tests", "observe/benches"]);
    for hit in find(&library, c.root, &needles, true) {
        out.push(("observe-pure", hit));
    }
}

/// The layer of a crate of the monitor (`tools-not-supervise`): a crate depends on none of a
/// higher layer.
fn layer(dir: &str) -> Option<u8> {
    match dir {
        "knobs" | "record" => Some(0),
        "observe" | "live" => Some(1),
        "supervise" | "charts" => Some(2),
        "lab" => Some(3),
        _ => None,
    }
}

/// `tools-not-supervise`; `dir_of` maps the workspace's packages to their directories.
fn tools_not_supervise(c: &Crate, dir_of: &BTreeMap<&str, &str>, out: &mut Found) {
    let Some(mine) = layer(&c.member.dir) else {
        return;
    };
    for (section, d) in &c.deps {
        let Some(theirs) = dir_of.get(d.as_str()).and_then(|dir| layer(dir)) else {
            continue;
        };
        let tool_on_supervise = (c.is("lab") || c.is("charts")) && d == "pendulum-supervise";
        if theirs > mine || tool_on_supervise {
            out.push(("tools-not-supervise", c.depends(d, section)));
        }
    }
}

/// `no-dependency-on-monitor`.
fn no_dependency_on_monitor(c: &Crate, out: &mut Found) {
    c.banned_dependencies("no-dependency-on-monitor", &["monitor"], out);
    if !c.is("monitor") {
        return;
    }
    if c.root.join("monitor/src/lib.rs").exists() {
        out.push((
            "no-dependency-on-monitor",
            "monitor/src/lib.rs exists: the monitor is a binary only".to_owned(),
        ));
    }
    if c.member.manifest.contains_key("lib") {
        out.push((
            "no-dependency-on-monitor",
            "monitor/Cargo.toml has a [lib]: the monitor is a binary only".to_owned(),
        ));
    }
}

/// `no-import-cycle`.
fn no_import_cycle(c: &Crate, out: &mut Found) {
    let src = c.root.join(&c.member.dir).join("src");
    for cycle in cycles(&import_graph(&src)) {
        out.push((
            "no-import-cycle",
            format!("{}: {}", c.member.package, cycle.join(" -> ")),
        ));
    }
}

/// `processes-independent`: the two children meet only through link.
fn processes_independent(c: &Crate, out: &mut Found) {
    match c.member.package.as_str() {
        "plant-proc" => c.banned_dependencies("processes-independent", &["controller-proc"], out),
        "controller-proc" => c.banned_dependencies("processes-independent", &["plant-proc"], out),
        _ => {}
    }
}

/// `rigwire-standalone`: what a firmware can take as it is.
fn rigwire_standalone(c: &Crate, out: &mut Found) {
    const RULE: &str = "rigwire-standalone";
    if !c.is("rigwire") {
        return;
    }
    let deps = c
        .member
        .manifest
        .get("dependencies")
        .and_then(toml::Value::as_table);
    for (name, spec) in deps.into_iter().flatten() {
        if !["crc32fast", "cobs"].contains(&name.as_str()) {
            out.push((RULE, c.depends(name, "dependencies")));
        } else if spec.get("default-features").and_then(toml::Value::as_bool) != Some(false) {
            out.push((
                RULE,
                format!(
                    "{} depends on {name} with its default (std) features",
                    c.member.package
                ),
            ));
        }
    }
    let lib = c.root.join(&c.member.dir).join("src/lib.rs");
    if !code_lines(&lib)
        .iter()
        .any(|(_, l)| l.contains("#![no_std]"))
    {
        out.push((RULE, format!("{} has no #![no_std]", c.member.dir)));
    }
    let src: Vec<PathBuf> = c
        .files
        .iter()
        .filter(|f| f.starts_with(c.root.join(&c.member.dir).join("src")))
        .cloned()
        .collect();
    for hit in find(
        &src,
        c.root,
        &["std::", "extern crate std", "alloc::"],
        true,
    ) {
        out.push((RULE, hit));
    }
}

/// Checks the workspace at `root`; every broken rule, or an error if it cannot be read.
pub fn check(root: &Path) -> Result<Vec<Violation>, String> {
    let ws = workspace_packages(root)?;
    let members = members(root)?;
    let dir_of: BTreeMap<&str, &str> = members
        .iter()
        .map(|m| (m.package.as_str(), m.dir.as_str()))
        .collect();
    let mut found = Vec::new();
    for member in &members {
        let c = Crate {
            root,
            member,
            deps: dependencies(&member.manifest, &ws),
            files: rust_files(&root.join(&member.dir)),
        };
        common_pure(&c, &mut found);
        iceoryx2_in_link_only(&c, &mut found);
        zenoh_in_bridge_only(&c, &mut found);
        mcap_in_record_only(&c, &mut found);
        plotters_in_charts_only(&c, &mut found);
        observe_pure(&c, &mut found);
        tools_not_supervise(&c, &dir_of, &mut found);
        no_dependency_on_monitor(&c, &mut found);
        no_import_cycle(&c, &mut found);
        processes_independent(&c, &mut found);
        rigwire_standalone(&c, &mut found);
    }
    Ok(found
        .into_iter()
        .map(|(rule, detail)| Violation { rule, detail })
        .collect())
}
