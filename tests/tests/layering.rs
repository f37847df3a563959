//! The workspace keeps its layering (`hil_tests::layering`): common is pure, only link names
//! iceoryx2, only record touches MCAP, only charts names plotters, observe names no process,
//! clock or plot, the monitor's
//! crates point one way and the tools do not use supervise, nothing depends on the monitor
//! binary, no crate's modules use each other in a circle, plant-proc and controller-proc do
//! not depend on each other, and rigwire (the firmware's codec) stands alone without std. The
//! checker is also run on a planted workspace that breaks every
//! rule, so that it is known to fail when it should.

use hil_tests::layering::{Violation, check};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the workspace root")
        .to_path_buf()
}

#[test]
fn layering_of_this_workspace_holds() {
    let v = check(&root()).expect("the workspace reads");
    assert!(v.is_empty(), "layering broken:\n{v:#?}");
}

/// A workspace that breaks every rule, in the ways a change could, beside the things the rules
/// allow: `(path, text)` of each file.
const PLANTED: &[(&str, &str)] = &[
    (
        "Cargo.toml",
        "[workspace]\nmembers = [\"common\", \"link\", \"runtime\", \"plant-proc\", \
         \"controller-proc\", \"knobs\", \"record\", \"observe\", \"supervise\", \"charts\", \
         \"lab\", \"monitor\", \"rigwire\", \"bridge\"]\n[workspace.dependencies]\n\
         controller = { path = \"controller-proc\", package = \"controller-proc\" }\n\
         supervise = { path = \"supervise\", package = \"pendulum-supervise\" }\n",
    ),
    // rigwire: std through a dependency and in its code, a workspace crate, no #![no_std];
    // core:: and a `std::` in a comment or string are fine.
    (
        "rigwire/Cargo.toml",
        "[package]\nname = \"pendulum-rigwire\"\n[dependencies]\ncrc32fast = \"1.5\"\n\
         cobs = { version = \"0.3\", default-features = false }\n\
         common = { path = \"../common\", package = \"pendulum-common\" }\n",
    ),
    (
        "rigwire/src/lib.rs",
        "//! no std:: here\nmod frame;\npub fn f() -> core::num::Wrapping<u8> { \
         core::num::Wrapping(\"std::x\".len() as u8) }\n",
    ),
    (
        "rigwire/src/frame.rs",
        "pub fn v() -> std::vec::Vec<u8> { Vec::new() }\n",
    ),
    // common, link, runtime, the two children.
    (
        "common/Cargo.toml",
        "[package]\nname = \"pendulum-common\"\n[dependencies]\nmcap = \"0.26\"\n",
    ),
    (
        "common/src/lib.rs",
        "//! Docs may say iceoryx2 and Instant freely.\n\
         pub fn t() -> std::time::Instant { std::time::Instant::now() }\n",
    ),
    (
        "link/Cargo.toml",
        "[package]\nname = \"pendulum-link\"\n[dependencies]\niceoryx2 = \"0.10\"\n",
    ),
    ("link/src/lib.rs", "use iceoryx2::prelude::*;\n"),
    ("runtime/Cargo.toml", "[package]\nname = \"hil-runtime\"\n"),
    ("runtime/src/lib.rs", "pub type N = iceoryx2::node::Node;\n"),
    (
        "plant-proc/Cargo.toml",
        "[package]\nname = \"plant-proc\"\n[dev-dependencies]\ncontroller.workspace = true\n",
    ),
    (
        "plant-proc/src/lib.rs",
        "// mcap::Writer in a comment is fine\n/* and mcap::Reader in a block */\n",
    ),
    (
        "controller-proc/Cargo.toml",
        "[package]\nname = \"controller-proc\"\n\
         [target.'cfg(unix)'.dependencies]\nplant-proc = { path = \"../plant-proc\" }\n",
    ),
    // The controller naming zenoh (keep it out of the loop's processes); the bridge may.
    (
        "controller-proc/src/lib.rs",
        "pub fn z() { let _ = zenoh::open; }\n",
    ),
    (
        "bridge/Cargo.toml",
        "[package]\nname = \"pendulum-bridge\"\n[dependencies]\nzenoh = \"1.10\"\n",
    ),
    ("bridge/src/lib.rs", "use zenoh::Wait;\n"),
    // knobs: on observe (a higher layer); an inline module's `super::` is its file's module,
    // so `case` does not use `parse`.
    (
        "knobs/Cargo.toml",
        "[package]\nname = \"pendulum-knobs\"\n[build-dependencies]\n\
         observe = { path = \"../observe\", package = \"pendulum-observe\" }\n",
    ),
    ("knobs/src/lib.rs", "mod case;\nmod parse;\n"),
    (
        "knobs/src/parse.rs",
        "use crate::case::Choice;\npub fn p() -> Choice { Choice }\n",
    ),
    (
        "knobs/src/case.rs",
        "pub struct Choice;\nfn parse() {}\nmod text {\n    use super::parse;\n}\n",
    ),
    // record: MCAP in its manifest, code and benches; on charts (a higher layer).
    (
        "record/Cargo.toml",
        "[package]\nname = \"pendulum-record\"\n[dependencies]\nmcap = \"0.26\"\n\
         pendulum-charts = { path = \"../charts\" }\n",
    ),
    ("record/src/lib.rs", "mod writer;\nmod reader;\n"),
    (
        "record/src/writer.rs",
        "use mcap::WriteOptions;\nfn x() { mcap::WriteOptions::new(); }\n",
    ),
    (
        "record/src/reader.rs",
        "fn r(b: &[u8]) { let _ = mcap::MessageStream::new(b); }\n",
    ),
    (
        "record/benches/write.rs",
        "fn w() { let _ = mcap::Writer::new(Vec::new()); }\n",
    ),
    // observe: a plot, a process, clocks, MCAP; names in docs and strings (also a string over
    // lines) do not count, nor its tests, which may use clocks and anything.
    (
        "observe/Cargo.toml",
        "[package]\nname = \"pendulum-observe\"\n[dependencies]\nplotters = \"0.3\"\n\
         [dev-dependencies]\nsupervise.workspace = true\n",
    ),
    ("observe/src/lib.rs", "mod report;\nmod timing;\n"),
    (
        "observe/src/timing.rs",
        "//! Instant::now() in a doc is fine.\n\
         pub fn t() { let _ = std::time::Instant::now(); }\n\
         pub fn r() { std::process::Command::new(\"x\"); }\n\
         pub fn n() -> u64 { runtime::now_ns() }\n\
         pub fn p() { let _ = plotters::prelude::BLACK; }\n\
         pub const S: &str = \"a string over lines,\n  SystemTime::now() in it\";\n\
         pub fn q() -> char { let c = '\"'; let _ = std::time::SystemTime::now(); c }\n\
         #[cfg(test)]\n\
         mod tests { use crate::report::R; fn t() { let _ = std::time::Instant::now(); } }\n",
    ),
    (
        "observe/src/report.rs",
        "use crate::timing::t;\npub struct R;\n\
         pub fn read(b: &[u8]) { let _ = mcap::MessageStream::new(b); }\n",
    ),
    // supervise: on lab (a higher layer) and on the monitor.
    (
        "supervise/Cargo.toml",
        "[package]\nname = \"pendulum-supervise\"\n\
         [dependencies]\npendulum-lab = { path = \"../lab\" }\n\
         pendulum-bridge = { path = \"../bridge\" }\n\
         [dev-dependencies]\nmonitor = { path = \"../monitor\" }\n",
    ),
    ("supervise/src/lib.rs", ""),
    // charts: on supervise; a `mod` declaration and a use of the parent are not a cycle;
    // plotters in its manifest and code is allowed.
    (
        "charts/Cargo.toml",
        "[package]\nname = \"pendulum-charts\"\n[dependencies]\nplotters = \"0.3\"\n\
         [dev-dependencies]\npendulum-supervise = { path = \"../supervise\" }\n",
    ),
    (
        "charts/src/lib.rs",
        "mod plot;\nuse plotters::prelude::*;\n",
    ),
    (
        "charts/src/plot/mod.rs",
        "mod marks;\nuse self::marks::Mark;\npub struct Figure;\n",
    ),
    (
        "charts/src/plot/marks.rs",
        "use super::Figure;\nuse crate::plot::Figure as F;\npub struct Mark;\n",
    ),
    // lab: on supervise; a cycle of three top-level modules (one use tree over lines) and a
    // `super::` cycle of two files of a folder.
    (
        "lab/Cargo.toml",
        "[package]\nname = \"pendulum-lab\"\n[dependencies]\nsupervise.workspace = true\n",
    ),
    (
        "lab/src/lib.rs",
        "mod linearize;\nmod paper;\nmod sweep;\nmod tune;\n",
    ),
    ("lab/src/paper.rs", "pub fn run() { crate::tune::go(); }\n"),
    // lab drawing a chart itself again (plotters in its docs does not count).
    (
        "lab/src/figures.rs",
        "//! Drawn with plotters::prelude.\nuse plotters::prelude::*;\n",
    ),
    (
        "lab/src/tune.rs",
        "use crate::linearize::poles;\npub fn go() { poles() }\n",
    ),
    (
        "lab/src/linearize.rs",
        "use crate::{\n    paper::{self, run},\n};\npub fn poles() {}\n",
    ),
    (
        "lab/src/sweep/mod.rs",
        "mod maps;\nmod output;\nuse maps::draw;\npub struct Sweep;\n",
    ),
    (
        "lab/src/sweep/maps.rs",
        "use super::output::Out;\nuse super::Sweep;\npub fn draw() {}\n",
    ),
    (
        "lab/src/sweep/output.rs",
        "pub struct Out;\nfn f() { super::maps::draw(); }\n",
    ),
    // monitor: MCAP in its code and [dependencies], a library; MCAP in its tests and
    // [dev-dependencies] is allowed.
    (
        "monitor/Cargo.toml",
        "[package]\nname = \"monitor\"\n[lib]\npath = \"src/lib.rs\"\n\
         [dependencies]\nmcap = \"0.26\"\n[dev-dependencies]\nmcap = \"0.26\"\n",
    ),
    (
        "monitor/src/main.rs",
        "fn main() { let _ = mcap::Writer::new(Vec::new()); }\n",
    ),
    ("monitor/src/lib.rs", "pub fn f() {}\n"),
    (
        "monitor/tests/cli.rs",
        "fn foreign() { let _ = mcap::Writer::new(Vec::new()); }\n",
    ),
];

/// The violations of [`PLANTED`], each as its rule and a part of its detail.
const EXPECTED: &[(&str, &str)] = &[
    ("common-pure", "common [dependencies] depends on mcap"),
    ("common-pure", "common/src/lib.rs:2: 'Instant'"),
    (
        "iceoryx2-in-link-only",
        "runtime/src/lib.rs:1: 'iceoryx2::'",
    ),
    (
        "mcap-in-record-only",
        "pendulum-common [dependencies] depends on mcap",
    ),
    (
        "mcap-in-record-only",
        "monitor [dependencies] depends on mcap",
    ),
    ("mcap-in-record-only", "monitor/src/main.rs:1: 'mcap::'"),
    ("mcap-in-record-only", "observe/src/report.rs:3: 'mcap::'"),
    (
        "observe-pure",
        "pendulum-observe [dependencies] depends on plotters",
    ),
    (
        "observe-pure",
        "pendulum-observe [dev-dependencies] depends on pendulum-supervise",
    ),
    (
        "plotters-in-charts-only",
        "lab/src/figures.rs:2: 'plotters::'",
    ),
    (
        "plotters-in-charts-only",
        "pendulum-observe [dependencies] depends on plotters",
    ),
    (
        "plotters-in-charts-only",
        "observe/src/timing.rs:5: 'plotters::'",
    ),
    ("observe-pure", "observe/src/timing.rs:2: 'Instant::now'"),
    (
        "observe-pure",
        "observe/src/timing.rs:3: 'std::process::Command'",
    ),
    ("observe-pure", "observe/src/timing.rs:4: 'now_ns('"),
    ("observe-pure", "observe/src/timing.rs:5: 'plotters::'"),
    ("observe-pure", "observe/src/timing.rs:8: 'SystemTime::now'"),
    (
        "tools-not-supervise",
        "pendulum-lab [dependencies] depends on pendulum-supervise",
    ),
    (
        "tools-not-supervise",
        "pendulum-charts [dev-dependencies] depends on pendulum-supervise",
    ),
    (
        "tools-not-supervise",
        "pendulum-record [dependencies] depends on pendulum-charts",
    ),
    (
        "tools-not-supervise",
        "pendulum-knobs [build-dependencies] depends on pendulum-observe",
    ),
    (
        "tools-not-supervise",
        "pendulum-observe [dev-dependencies] depends on pendulum-supervise",
    ),
    (
        "tools-not-supervise",
        "pendulum-supervise [dependencies] depends on pendulum-lab",
    ),
    (
        "no-dependency-on-monitor",
        "pendulum-supervise [dev-dependencies] depends on monitor",
    ),
    ("no-dependency-on-monitor", "monitor/src/lib.rs exists"),
    ("no-dependency-on-monitor", "monitor/Cargo.toml has a [lib]"),
    (
        "no-import-cycle",
        "pendulum-lab: linearize -> paper -> tune -> linearize",
    ),
    (
        "no-import-cycle",
        "pendulum-lab: sweep::maps -> sweep::output -> sweep::maps",
    ),
    (
        "processes-independent",
        "plant-proc [dev-dependencies] depends on controller-proc",
    ),
    (
        "processes-independent",
        "controller-proc [target.cfg(unix).dependencies] depends on plant-proc",
    ),
    (
        "rigwire-standalone",
        "pendulum-rigwire depends on crc32fast with its default (std) features",
    ),
    (
        "rigwire-standalone",
        "pendulum-rigwire [dependencies] depends on common",
    ),
    ("rigwire-standalone", "rigwire has no #![no_std]"),
    ("rigwire-standalone", "rigwire/src/frame.rs:1"),
    (
        "zenoh-in-bridge-only",
        "controller-proc/src/lib.rs:1: 'zenoh::'",
    ),
    (
        "zenoh-in-bridge-only",
        "pendulum-supervise [dependencies] depends on pendulum-bridge",
    ),
];

/// [`PLANTED`], written to a new temporary directory.
fn planted() -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "layering-planted-{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos())
    ));
    for (rel, text) in PLANTED {
        let p = dir.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    }
    dir
}

fn has(v: &[Violation], rule: &str, detail: &str) -> bool {
    v.iter()
        .any(|x| x.rule == rule && x.detail.contains(detail))
}

#[test]
fn the_layering_checker_finds_planted_violations() {
    let dir = planted();
    let v = check(&dir).expect("the planted workspace reads");
    let _ = std::fs::remove_dir_all(&dir);
    for (rule, detail) in EXPECTED {
        assert!(has(&v, rule, detail), "missing {rule}: {detail} in\n{v:#?}");
    }
    // Exactly the two planted cycles: not the `mod` declarations, the uses of a parent, the
    // inline module's `super::` (knobs) or the tests' use (observe).
    let cycles: Vec<&str> = v
        .iter()
        .filter(|x| x.rule == "no-import-cycle")
        .map(|x| x.detail.as_str())
        .collect();
    assert_eq!(
        cycles,
        [
            "pendulum-lab: linearize -> paper -> tune -> linearize",
            "pendulum-lab: sweep::maps -> sweep::output -> sweep::maps",
        ],
        "{v:#?}"
    );
    // Allowed: iceoryx2 in link; MCAP in record (its code, benches and manifest) and in the
    // monitor's tests and dev-dependencies; plotters in charts; names in comments and strings.
    for allowed in [
        "link/src",
        "record/",
        "pendulum-record [dependencies] depends on mcap",
        "monitor/tests",
        "monitor [dev-dependencies]",
        "charts/src",
        "pendulum-charts [dependencies] depends on plotters",
        "plant-proc/src",
        "bridge/",
    ] {
        assert!(
            !v.iter().any(|x| x.detail.contains(allowed)),
            "{allowed}: {v:#?}"
        );
    }
    // observe's clock in a doc, in a string over lines and in its tests does not count.
    let timing: Vec<&str> = v
        .iter()
        .filter(|x| x.rule == "observe-pure")
        .filter_map(|x| x.detail.strip_prefix("observe/src/timing.rs:"))
        .filter_map(|d| d.split(':').next())
        .collect();
    assert_eq!(timing, ["2", "3", "4", "5", "8"], "{v:#?}");
    assert_eq!(v.len(), 36, "{v:#?}");
}
