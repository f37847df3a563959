//! `monitor run --rig`: which rig the plant drives, and starting `rig-emulator` when asked.
//!
//! * `sim`: the simulated cart-pole inside `plant-proc` (the default);
//! * `emulator`: the monitor starts `rig-emulator` on a free loopback port (its log in
//!   `DIR/rig.log`, its counters in `DIR/rig.json`) and the plant drives it over UDP, so the
//!   whole wire path runs on this machine;
//! * `serial-emulator`: the monitor starts `rig-emulator --serial` on a pseudo-terminal (921 600
//!   baud emulated, with the run's calibration `DIR/rig.toml`) and the plant drives it as a serial
//!   rig, counts and all;
//! * `udp://HOST:PORT[?...]`, `serial:PATH[?...]`: a rig (or an emulator someone else started)
//!   that is already listening.

use anyhow::{Context, Result, bail};
use core::fmt;
use rig::{RigSpec, SerialConfig, UdpConfig};
use runtime::ChildGuard;
use std::path::Path;
use std::process::{Command, Stdio};
use std::str::FromStr;
use std::time::{Duration, Instant};

/// The rig chosen on the command line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RigChoice {
    /// A rig `plant-proc` can open by itself.
    Spec(RigSpec),
    /// `rig-emulator`, started by the monitor on loopback (UDP) or on a pty (serial).
    Emulator(Line),
}

/// How the monitor's own emulator is reached.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Line {
    /// UDP on loopback (`--rig emulator`).
    Udp,
    /// A serial line on a pseudo-terminal (`--rig serial-emulator`).
    Serial,
}

impl RigChoice {
    /// Whether the rig reports counts and needs its calibration (`rig.toml`).
    pub fn needs_calibration(&self) -> bool {
        match self {
            Self::Spec(s) => s.needs_calibration(),
            Self::Emulator(line) => *line == Line::Serial,
        }
    }
}

impl FromStr for RigChoice {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "emulator" => return Ok(Self::Emulator(Line::Udp)),
            "serial-emulator" => return Ok(Self::Emulator(Line::Serial)),
            _ => {}
        }
        let spec = s
            .parse::<RigSpec>()
            .map_err(|e| format!("{e}, or emulator, or serial-emulator"))?;
        if let RigSpec::Udp(cfg) = &spec {
            reachable(cfg.addr)?;
        }
        Ok(Self::Spec(spec))
    }
}

/// Refuses an address no rig can answer from: port 0 (which asks the OS for any free port: a
/// listener's address, not a peer's) and the unspecified address (`0.0.0.0`, `[::]`: "every
/// interface", also a listener's).
fn reachable(addr: std::net::SocketAddr) -> Result<(), String> {
    if addr.port() == 0 {
        return Err(format!(
            "udp://{addr}: port 0 is no rig's port (it means any free port, for a listener); \
             give the port the rig listens on"
        ));
    }
    if addr.ip().is_unspecified() {
        return Err(format!(
            "udp://{addr}: {} means every interface, for a listener; give the rig's address",
            addr.ip()
        ));
    }
    Ok(())
}

impl fmt::Display for RigChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Spec(s) => s.fmt(f),
            Self::Emulator(Line::Udp) => f.write_str("emulator"),
            Self::Emulator(Line::Serial) => f.write_str("serial-emulator"),
        }
    }
}

/// A started emulator and the rig spec that reaches it.
pub struct StartedEmulator {
    /// The child; stopped (SIGTERM, then SIGKILL) when dropped.
    pub child: ChildGuard,
    /// `udp://127.0.0.1:PORT`, or `serial:/dev/pts/N`.
    pub spec: RigSpec,
}

/// Starts `bin` (rig-emulator) on `line` with the scenario at `scenario` and more options `args`
/// (the real-time settings `monitor run` gives it, a test's rig rules; for a serial line, its
/// `--calibration`), writing into `out`, and waits up to `timeout` for the address it listens
/// on (a serial one: its pty's path).
pub fn start_emulator(
    bin: &Path,
    line: Line,
    scenario: &Path,
    out: &Path,
    timeout: Duration,
    args: &[String],
) -> Result<StartedEmulator> {
    let addr_file = out.join("rig.addr");
    let log = out.join("rig.log");
    let mut cmd = Command::new(bin);
    std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
    cmd.arg("--scenario").arg(scenario);
    match line {
        Line::Udp => cmd.arg("--listen").arg("127.0.0.1:0"),
        Line::Serial => cmd.arg("--serial"),
    };
    cmd.arg("--stats-out")
        .arg(out.join("rig.json"))
        .args(runtime::ParentArgs::this_process().to_args())
        .args(args)
        .stdin(Stdio::null())
        .stdout(
            std::fs::File::create(&addr_file)
                .with_context(|| format!("creating {}", addr_file.display()))?,
        )
        .stderr(
            std::fs::File::create(&log).with_context(|| format!("creating {}", log.display()))?,
        );
    let mut child = ChildGuard::spawn("rig-emulator", &mut cmd)
        .with_context(|| format!("starting {}", bin.display()))?;
    let start = Instant::now();
    loop {
        let text = std::fs::read_to_string(&addr_file).unwrap_or_default();
        if let Some(text_line) = text.lines().next().filter(|_| text.contains('\n')) {
            let printed = text_line.trim();
            let spec = match line {
                Line::Udp => UdpConfig::parse(printed).map(RigSpec::Udp),
                Line::Serial => SerialConfig::parse(printed).map(RigSpec::Serial),
            }
            .map_err(|e| anyhow::anyhow!("rig-emulator printed '{printed}': {e}"))?;
            return Ok(StartedEmulator { child, spec });
        }
        if let Some(status) = child.try_wait()? {
            bail!(
                "rig-emulator exited with {status} before listening (see {})",
                log.display()
            );
        }
        if start.elapsed() > timeout {
            bail!(
                "rig-emulator did not listen within {timeout:?} (see {})",
                log.display()
            );
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn choices_parse() {
        assert_eq!("emulator".parse(), Ok(RigChoice::Emulator(Line::Udp)));
        assert_eq!(
            "serial-emulator".parse(),
            Ok(RigChoice::Emulator(Line::Serial))
        );
        assert!(matches!(
            "serial:/dev/ttyACM0".parse::<RigChoice>(),
            Ok(RigChoice::Spec(RigSpec::Serial(_)))
        ));
        assert_eq!("sim".parse(), Ok(RigChoice::Spec(RigSpec::Sim)));
        assert!(matches!(
            "udp://127.0.0.1:7".parse::<RigChoice>(),
            Ok(RigChoice::Spec(RigSpec::Udp(_)))
        ));
        assert!(
            "tcp://x"
                .parse::<RigChoice>()
                .unwrap_err()
                .contains("emulator")
        );
    }

    #[test]
    fn an_address_no_rig_answers_from_is_refused() {
        let e = |s: &str| s.parse::<RigChoice>().unwrap_err();
        assert!(e("udp://127.0.0.1:0").contains("port 0 is no rig's port"));
        assert!(e("udp://0.0.0.0:5000").contains("0.0.0.0 means every interface"));
        assert!(e("udp://[::]:5000").contains(":: means every interface"));
        assert!("udp://[::1]:5000".parse::<RigChoice>().is_ok());
    }
}
