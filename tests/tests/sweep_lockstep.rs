//! A campaign's in-process rows against the real processes: runs picked from
//! a `monitor sweep` (one that fell, ones with jitter, noise, dropout,
//! quantization and a model error) are re-run by the sweep's own check
//! through `monitor run --clock lockstep` (plant-proc, controller-proc, the
//! recorder), and this test compares each report with its CSV row itself,
//! bit for bit.

use hil_tests::{OutDir, bin_dir, run_with_limit, unique_prefix};
use std::collections::HashMap;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(900);

/// 2^6 points x 3 controllers = 192 runs of 4 s.
const CAMPAIGN: [&str; 20] = [
    "--controller",
    "all",
    "--duration",
    "4s",
    "--latency",
    "0ms,150ms",
    "--cmd-jitter",
    "0ms,3ms",
    "--noise-angle",
    "0,1e-3",
    "--dropout-prob",
    "0,0.01",
    "--encoder-cpr",
    "0,4096",
    "--model-l",
    "0,20",
    "--jitter",
    "exponential",
    "--sample-seed",
    "5",
];

fn sweep(out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(bin_dir().join("monitor"));
    c.arg("sweep")
        .args(CAMPAIGN)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .args(extra);
    c
}

/// The CSV as one map per row, by column.
fn rows(csv: &str) -> Vec<HashMap<String, String>> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            header
                .iter()
                .zip(l.split(','))
                .map(|(k, v)| ((*k).to_owned(), v.to_owned()))
                .collect()
        })
        .collect()
}

fn f(row: &HashMap<String, String>, k: &str) -> f64 {
    row[k]
        .parse()
        .unwrap_or_else(|e| panic!("{k} = {:?}: {e}", row[k]))
}

#[test]
fn picked_runs_give_their_rows_bit_for_bit_through_the_real_processes() {
    let out = OutDir::new(&unique_prefix("sweep-lockstep"));
    let dir = out.path().join("sweep");
    let (st, _, err) = run_with_limit("sweep", sweep(&dir, &["--no-check"]), LIMIT);
    assert!(st.success(), "{err}");
    let csv = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    let all = rows(&csv);
    assert_eq!(all.len(), 192);
    let pick = |what: &str, ok: &dyn Fn(&HashMap<String, String>) -> bool| -> u64 {
        all.iter()
            .find(|r| ok(r))
            .unwrap_or_else(|| panic!("no run that {what}"))["run"]
            .parse()
            .unwrap()
    };
    let fell = pick("fell", &|r| {
        r["controller"] == "hrntsmc" && r["stable"] == "false"
    });
    let everything = pick("has every fault and stayed up", &|r| {
        r["controller"] == "hrntsmc"
            && r["stable"] == "true"
            && f(r, "cmd_jitter_ms") > 0.0
            && f(r, "noise_angle_rad") > 0.0
            && f(r, "dropout_prob") > 0.0
            && f(r, "encoder_cpr") > 0.0
            && f(r, "model_l_pct") > 0.0
    });
    let chsmc = pick("is a CHSMC with jitter", &|r| {
        r["controller"] == "chsmc" && f(r, "cmd_jitter_ms") > 0.0 && f(r, "model_l_pct") > 0.0
    });
    let picked = format!("{fell},{everything},{chsmc}");

    // The same campaign, resumed: nothing left to run but the check, of a
    // random sample of 2 and of the runs picked.
    let (st, stdout, err) = run_with_limit(
        "sweep-check",
        sweep(&dir, &["--resume", "--check", "2", "--check-runs", &picked]),
        LIMIT,
    );
    assert!(st.success(), "{err}\n{stdout}");
    assert!(stdout.contains("match their rows bit for bit"), "{stdout}");
    let checks: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("check.json")).unwrap()).unwrap();
    let checks = checks.as_array().unwrap();
    assert!(checks.len() >= 3, "{checks:?}");
    for c in checks {
        assert_eq!(c["mismatches"], serde_json::json!([]), "{c}");
        assert!(c["error"].is_null(), "{c}");
        assert!(c["compared"].as_u64().unwrap() >= 12, "{c}");
    }

    // And independently of the sweep's own comparison: each report against its CSV row.
    for run in [fell, everything, chsmc] {
        let row = all.iter().find(|r| r["run"] == run.to_string()).unwrap();
        let p = dir.join(format!("check/run-{run}/report.json"));
        let rep: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        let mut fields = vec![
            ("iae_x1", &rep["metrics"]["iae_x1"]),
            ("iae_x3", &rep["metrics"]["iae_x3"]),
            ("eci", &rep["metrics"]["eci"]),
            ("aice_100ms", &rep["metrics"]["aice_100ms"]),
            ("aice_1ms", &rep["metrics"]["aice_1ms"]),
            ("max_abs_u", &rep["max_abs_u"]),
            ("peak_cart_error", &rep["peak_cart_error"]),
            ("ticks", &rep["ticks"]),
            ("missed_cycles", &rep["missed_cycles"]),
        ];
        if row["controller"] == "hrntsmc" {
            fields.extend([
                ("leso_n1_rms", &rep["leso"]["n1_err_rms"]),
                ("leso_n2_rms", &rep["leso"]["n2_err_rms"]),
                ("leso_n1_max", &rep["leso"]["n1_err_max"]),
                ("leso_n2_max", &rep["leso"]["n2_err_max"]),
                ("leso_samples", &rep["leso"]["samples"]),
            ]);
        }
        for (k, v) in fields {
            let ours = f(row, k);
            let theirs = v.as_f64().unwrap_or_else(|| panic!("run {run}: {k} = {v}"));
            assert_eq!(
                ours.to_bits(),
                theirs.to_bits(),
                "run {run}: {k} {ours} in process, {theirs} in lockstep"
            );
        }
        assert_eq!(rep["stable"].as_bool().unwrap().to_string(), row["stable"]);
        if row["stable"] == "false" {
            let at = rep["fell_at_s"].as_f64().unwrap();
            assert_eq!(
                at.to_bits(),
                f(row, "fell_at_s").to_bits(),
                "run {run}: fell_at_s"
            );
        }
    }
}

#[test]
fn a_guarded_base_trips_in_process_and_in_lockstep_alike() {
    let out = OutDir::new(&unique_prefix("sweep-trip"));
    // A scenario file keeps its [safety] (on by default): jittered command latency leaves
    // ticks without a fresh command, and two in a row trip a 2 ms watchdog.
    let scenario = out.path().join("guarded.toml");
    std::fs::write(
        &scenario,
        "base = { case = 2 }\n[safety]\nwatchdog = \"2ms\"\n",
    )
    .unwrap();
    let dir = out.path().join("sweep");
    let mut c = Command::new(bin_dir().join("monitor"));
    c.arg("sweep")
        .arg("--scenario")
        .arg(&scenario)
        .args(["--duration", "2s", "--cmd-jitter", "3ms", "--jitter"])
        .args(["exponential", "--check", "1", "--quiet", "--out"])
        .arg(&dir);
    let (st, stdout, err) = run_with_limit("sweep-trip", c, LIMIT);
    assert!(st.success(), "{err}\n{stdout}");
    let csv = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    let all = rows(&csv);
    assert_eq!(all.len(), 1);
    assert_eq!(all[0]["trip_rule"], "watchdog", "{csv}");
    let tick: u64 = all[0]["trip_tick"].parse().unwrap();
    let checks: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("check.json")).unwrap()).unwrap();
    let c = &checks[0];
    assert_eq!(c["mismatches"], serde_json::json!([]), "{c}");
    assert!(c["error"].is_null(), "{c}");
    let rep: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("check/run-0/report.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(rep["trips"][0]["rule"], "watchdog", "{rep}");
    assert_eq!(rep["trips"][0]["tick"].as_u64(), Some(tick));
}
