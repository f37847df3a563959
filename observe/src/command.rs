//! The offline commands of the `monitor` binary on a recorded run, each one call from its
//! options to what it prints and how it exits ([`runtime::Done`]).

use crate::{analyze, compare, export, recover, replay};
use anyhow::Result;
use runtime::{Done, Exit};

/// `monitor analyze`. Exit codes: 0 done, 1 an error, 2 bad input (an option, a file that is
/// not a readable recording, or a file of this harness whose CRCs were zeroed after it was
/// written: its report is still printed, and written with `--out`, with the finding).
pub fn analyze(a: &analyze::AnalyzeArgs) -> Result<Done> {
    let (report, counts) = analyze::run(a)?;
    let mut done = if a.json {
        Done::ok(format!("{}\n", report.json()?))
    } else {
        let files: Vec<String> = a.files.iter().map(|f| f.display().to_string()).collect();
        Done::ok(format!(
            "{}\nread {} messages in {} chunks from {}\n",
            report.markdown(),
            counts.total() + counts.other,
            counts.chunks,
            files.join(" ")
        ))
    };
    if !report.integrity.is_empty() {
        for f in &report.integrity {
            done = done.note(format!("error: {f}"));
        }
        done = done.exit(Exit::BadInput);
    }
    Ok(done)
}

/// `monitor recover`.
pub fn recover(a: &recover::RecoverArgs) -> Result<Done> {
    let r = recover::run(a)?;
    Ok(Done::ok(if a.json {
        format!("{}\n", recover::json(&r)?)
    } else {
        r.summary()
    }))
}

/// `monitor compare`.
pub fn compare(a: &compare::CompareArgs) -> Result<Done> {
    let c = compare::run(a)?;
    Ok(Done::ok(if a.json {
        format!("{}\n", serde_json::to_string_pretty(&c)?)
    } else {
        c.markdown()
    }))
}

/// `monitor replay`. Exit code 4: the recorded controller was replayed and did not reproduce
/// its forces.
pub fn replay(a: &replay::ReplayArgs) -> Result<Done> {
    let r = replay::run(a)?;
    let done = Done::ok(if a.json {
        format!("{}\n", serde_json::to_string_pretty(&r)?)
    } else {
        r.summary()
    });
    Ok(if r.same_controller && !r.reproduced {
        done.exit(Exit::NotReproduced)
    } else {
        done
    })
}

/// `monitor export`.
pub fn export(a: &export::ExportArgs) -> Result<Done> {
    let mut done = Done::ok("");
    for w in export::run(a)? {
        done.line(format_args!("{} ({} rows)", w.path.display(), w.rows));
    }
    Ok(done)
}
