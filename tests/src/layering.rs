//! The workspace's layering rules, checked from its manifests and sources:
//!
//! | rule | how it is checked |
//! | --- | --- |
//! | `common` names no iceoryx2, no MCAP and no clock | its manifest has no `iceoryx2`, `mcap`, `runtime` (the clock), `nix` or `libc` dependency; its code has no `iceoryx2::`, `mcap::`, `Instant`, `SystemTime`, `UNIX_EPOCH`, `now_ns` or `clock_gettime` |
//! | only `link` names iceoryx2 | no other manifest depends on `iceoryx2`; no other code has `iceoryx2::` or `use iceoryx2` |
//! | only the monitor's recording module writes MCAP | no code outside `monitor/src/record.rs`, `monitor/src/record/` and the monitor's tests and benches has `mcap::Writer`, `mcap::WriteOptions` or `mcap::write`; only the monitor's manifest depends on `mcap` |
//! | `plant-proc` and `controller-proc` do not depend on each other | neither manifest names the other in `[dependencies]`, `[dev-dependencies]` or `[build-dependencies]` (also per target) |
//!
//! Code means Rust source with its comments (`//` to the end of a line) and the insides of its
//! string literals removed, so that prose about iceoryx2 or clocks in docs, and strings that
//! merely name them, do not count. (A string that spans lines is not followed; none of the
//! rules needs it.)

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One broken rule.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Violation {
    /// Which rule: `common-pure`, `iceoryx2-in-link-only`, `mcap-in-recording-only`,
    /// `processes-independent`.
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

/// One line of code without its `//` comment and with the insides of its string literals
/// blanked (`"..."`), so that neither prose nor a string that merely names something counts.
fn code_of(line: &str) -> String {
    let mut out = String::with_capacity(line.len());
    let mut chars = line.chars().peekable();
    let mut in_string = false;
    while let Some(c) = chars.next() {
        if in_string {
            match c {
                '\\' => {
                    chars.next();
                }
                '"' => {
                    in_string = false;
                    out.push('"');
                }
                _ => {}
            }
        } else if c == '/' && chars.peek() == Some(&'/') {
            break;
        } else {
            in_string = c == '"';
            out.push(c);
        }
    }
    out
}

/// The code of a source file, line by line (see [`code_of`]).
fn code_lines(path: &Path) -> Vec<(usize, String)> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, code_of(l)))
        .filter(|(_, l)| !l.trim().is_empty())
        .collect()
}

fn find(files: &[PathBuf], root: &Path, needles: &[&str]) -> Vec<String> {
    let mut hits = Vec::new();
    for f in files {
        for (n, line) in code_lines(f) {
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

/// Checks the workspace at `root`; every broken rule, or an error if it cannot be read.
pub fn check(root: &Path) -> Result<Vec<Violation>, String> {
    let ws = workspace_packages(root)?;
    let members = members(root)?;
    let mut out = Vec::new();
    let mut violation = |rule, detail| out.push(Violation { rule, detail });
    for m in &members {
        let deps = dependencies(&m.manifest, &ws);
        let files = rust_files(&root.join(&m.dir));
        let is = |dir: &str| m.dir == dir;
        // common: pure.
        if is("common") {
            for (section, d) in &deps {
                if ["iceoryx2", "mcap", "hil-runtime", "nix", "libc"].contains(&d.as_str()) {
                    violation("common-pure", format!("common [{section}] depends on {d}"));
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
            for hit in find(&files, root, &needles) {
                violation("common-pure", hit);
            }
        }
        // iceoryx2: link only.
        if !is("link") {
            for (section, d) in &deps {
                if d == "iceoryx2" {
                    violation(
                        "iceoryx2-in-link-only",
                        format!("{} [{section}] depends on iceoryx2", m.package),
                    );
                }
            }
            for hit in find(&files, root, &["iceoryx2::", "use iceoryx2"]) {
                violation("iceoryx2-in-link-only", hit);
            }
        }
        // MCAP writing: the monitor's recording module only.
        if !is("monitor") {
            for (section, d) in &deps {
                if d == "mcap" {
                    violation(
                        "mcap-in-recording-only",
                        format!("{} [{section}] depends on mcap", m.package),
                    );
                }
            }
        }
        // Outside the recording module only the monitor's tests and benches may write MCAP
        // themselves: the tests fabricate files of other programs, which our writer cannot
        // make, and the benches measure the mcap crate's writer with the recording module's
        // options against others.
        let recording = |f: &&PathBuf| {
            let rel = f.strip_prefix(root).unwrap_or(f);
            !(rel.starts_with("monitor/src/record")
                || rel == Path::new("monitor/src/record.rs")
                || rel.starts_with("monitor/tests")
                || rel.starts_with("monitor/benches"))
        };
        let outside: Vec<PathBuf> = files.iter().filter(recording).cloned().collect();
        for hit in find(
            &outside,
            root,
            &["mcap::Writer", "mcap::WriteOptions", "mcap::write"],
        ) {
            violation("mcap-in-recording-only", hit);
        }
        // The two children meet only through link.
        let other = match m.package.as_str() {
            "plant-proc" => Some("controller-proc"),
            "controller-proc" => Some("plant-proc"),
            _ => None,
        };
        if let Some(other) = other {
            for (section, d) in &deps {
                if d == other {
                    violation(
                        "processes-independent",
                        format!("{} [{section}] depends on {other}", m.package),
                    );
                }
            }
        }
    }
    Ok(out)
}
