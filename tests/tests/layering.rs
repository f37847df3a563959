//! The workspace keeps its layering (`hil_tests::layering`): common is pure, only link names
//! iceoryx2, only the monitor's recording module writes MCAP, and plant-proc and
//! controller-proc do not depend on each other. The checker is also run on a planted
//! workspace that breaks every rule, so that it is known to fail when it should.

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

fn write(dir: &Path, rel: &str, text: &str) {
    let p = dir.join(rel);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(p, text).unwrap();
}

/// A workspace that breaks every rule once, in the ways a change could.
fn planted() -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "layering-planted-{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos())
    ));
    write(
        &dir,
        "Cargo.toml",
        "[workspace]\nmembers = [\"common\", \"link\", \"runtime\", \"plant-proc\", \
         \"controller-proc\", \"monitor\"]\n[workspace.dependencies]\n\
         controller = { path = \"controller-proc\", package = \"controller-proc\" }\n",
    );
    let manifest = |name: &str, deps: &str| format!("[package]\nname = \"{name}\"\n{deps}");
    write(
        &dir,
        "common/Cargo.toml",
        &manifest("pendulum-common", "[dependencies]\nmcap = \"0.26\"\n"),
    );
    write(
        &dir,
        "common/src/lib.rs",
        "//! Docs may say iceoryx2 and Instant freely.\n\
         pub fn t() -> std::time::Instant { std::time::Instant::now() }\n",
    );
    write(
        &dir,
        "link/Cargo.toml",
        &manifest("pendulum-link", "[dependencies]\niceoryx2 = \"0.10\"\n"),
    );
    write(&dir, "link/src/lib.rs", "use iceoryx2::prelude::*;\n");
    write(&dir, "runtime/Cargo.toml", &manifest("hil-runtime", ""));
    write(
        &dir,
        "runtime/src/lib.rs",
        "pub type N = iceoryx2::node::Node;\n",
    );
    write(
        &dir,
        "plant-proc/Cargo.toml",
        &manifest(
            "plant-proc",
            "[dev-dependencies]\ncontroller.workspace = true\n",
        ),
    );
    write(
        &dir,
        "plant-proc/src/lib.rs",
        "// mcap::Writer in a comment is fine\n",
    );
    write(
        &dir,
        "controller-proc/Cargo.toml",
        &manifest(
            "controller-proc",
            "[target.'cfg(unix)'.dependencies]\nplant-proc = { path = \"../plant-proc\" }\n",
        ),
    );
    write(&dir, "controller-proc/src/lib.rs", "");
    write(
        &dir,
        "monitor/Cargo.toml",
        &manifest("monitor", "[dependencies]\nmcap = \"0.26\"\n"),
    );
    write(
        &dir,
        "monitor/src/record.rs",
        "fn w() { let _ = mcap::Writer::new(Vec::new()); }\n",
    );
    write(
        &dir,
        "monitor/src/record/writer.rs",
        "use mcap::WriteOptions;\nfn x() { mcap::WriteOptions::new(); }\n",
    );
    write(
        &dir,
        "monitor/src/report.rs",
        "fn w() { let _ = mcap::Writer::new(Vec::new()); }\n",
    );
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
    for (rule, detail) in [
        ("common-pure", "common [dependencies] depends on mcap"),
        ("common-pure", "common/src/lib.rs:2: 'Instant'"),
        (
            "mcap-in-recording-only",
            "pendulum-common [dependencies] depends on mcap",
        ),
        (
            "iceoryx2-in-link-only",
            "runtime/src/lib.rs:1: 'iceoryx2::'",
        ),
        ("mcap-in-recording-only", "monitor/src/report.rs:1"),
        (
            "processes-independent",
            "plant-proc [dev-dependencies] depends on controller-proc",
        ),
        (
            "processes-independent",
            "controller-proc [target.cfg(unix).dependencies] depends on plant-proc",
        ),
    ] {
        assert!(has(&v, rule, detail), "missing {rule}: {detail} in\n{v:#?}");
    }
    // Allowed: iceoryx2 in link, MCAP writing in the recording module, names in comments.
    assert!(!v.iter().any(|x| x.detail.contains("link/src")), "{v:#?}");
    assert!(
        !v.iter().any(|x| x.detail.contains("monitor/src/record")),
        "{v:#?}"
    );
    assert!(
        !v.iter().any(|x| x.detail.contains("plant-proc/src")),
        "{v:#?}"
    );
    assert_eq!(v.len(), 7, "{v:#?}");
}
