//! `pendulum-rig` (lib name `rig`): rigs over a real wire, and the suite every rig must pass.
//!
//! * [`wire`]: the compact, versioned binary protocol (sequence numbers, session tokens,
//!   CRC-32) between the PC and a rig's microcontroller, over UDP;
//! * [`udp::UdpRig`]: the PC's driver, a `common::rig::Rig`;
//! * [`emulator::Emulator`]: the far side, the simulated cart-pole behind a socket
//!   (`rig-emulator`), so the whole path runs on one machine over loopback;
//! * [`conformance`]: the checks every `Rig` must pass (signs, units, step response, watchdog,
//!   limit trips, timing counts), run against `SimRig` and against `UdpRig` with the emulator,
//!   or against real hardware;
//! * [`serial::SerialRig`]: the driver for a rig on a serial line, speaking the compact protocol
//!   of the `no_std` crate `rigwire` (which the rig's firmware shares), with the rig's
//!   [`calibration`] (`rig.toml`: what its counts mean);
//! * [`serial_emulator::SerialEmulator`]: the simulated cart-pole behind a pseudo-terminal
//!   (`rig-emulator --serial`), with the line's bandwidth and faults on its bytes;
//! * [`RigSpec`]: the rig as chosen on the command line (`--rig sim`, `--rig udp://ADDR` or
//!   `--rig serial:PATH`).
//!
//! `docs/rig-contract.md` is the driver author's guide. This crate does no control math and
//! names no iceoryx2 type.

pub mod calibration;
pub mod conformance;
pub mod driver;
pub mod emulator;
pub mod serial;
pub mod serial_emulator;
pub mod udp;
pub mod wire;

use core::fmt;

use calibration::Calibration;
use std::str::FromStr;

pub use driver::Pacing;
pub use serial::{SerialConfig, SerialRig};
pub use udp::{UdpConfig, UdpRig};

/// The rig a plant drives, by its one name on the command line.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum RigSpec {
    /// The simulated cart-pole in process (`common::rig::SimRig`): `sim`.
    #[default]
    Sim,
    /// A rig (or `rig-emulator`) over UDP: `udp://HOST:PORT[?reply_us=N&lost_after=N&patience_ms=N]`.
    Udp(UdpConfig),
    /// A rig (or `rig-emulator --serial`) on a serial line, which reports counts (its
    /// calibration says what they mean):
    /// `serial:PATH[?baud=N&reply_us=N&lost_after=N&patience_ms=N]`.
    Serial(SerialConfig),
}

impl RigSpec {
    /// Whether this is a real rig (anything but the simulation), which must run guarded.
    pub fn is_hardware(&self) -> bool {
        !matches!(self, Self::Sim)
    }

    /// Whether the rig reports counts and needs its calibration (`rig.toml`).
    pub fn needs_calibration(&self) -> bool {
        matches!(self, Self::Serial(_))
    }

    /// Opens a session with a wire rig (not [`Sim`](Self::Sim), which the caller builds from
    /// its scenario), driven with `pacing`; a serial rig needs its `calibration`.
    pub fn connect(
        &self,
        pacing: Pacing,
        calibration: Option<&Calibration>,
    ) -> anyhow::Result<Box<dyn common::rig::Rig>> {
        Ok(match self {
            Self::Sim => anyhow::bail!("the simulated rig is built in process, not connected to"),
            Self::Udp(cfg) => Box::new(UdpRig::connect(*cfg, pacing)?),
            Self::Serial(cfg) => {
                let cal = calibration.ok_or_else(|| {
                    anyhow::anyhow!(
                        "serial:{}: a serial rig reports counts; give its calibration \
                         (--rig-calibration rig.toml, see docs/rig-contract.md)",
                        cfg.path
                    )
                })?;
                Box::new(SerialRig::connect(cfg.clone(), cal.clone(), pacing)?)
            }
        })
    }
}

impl FromStr for RigSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        if s == "sim" {
            return Ok(Self::Sim);
        }
        if let Some(rest) = s.strip_prefix("udp://") {
            return UdpConfig::parse(rest).map(Self::Udp);
        }
        if let Some(rest) = s.strip_prefix("serial:") {
            return SerialConfig::parse(rest).map(Self::Serial);
        }
        Err(format!(
            "'{s}' is not a rig: use sim, udp://HOST:PORT or serial:PATH"
        ))
    }
}

impl fmt::Display for RigSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Sim => f.write_str("sim"),
            Self::Udp(c) => write!(f, "udp://{}", c.to_query()),
            Self::Serial(c) => write!(f, "serial:{}", c.to_query()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_print_back() {
        assert_eq!("sim".parse::<RigSpec>(), Ok(RigSpec::Sim));
        let u: RigSpec = "udp://127.0.0.1:9000".parse().unwrap();
        assert!(u.is_hardware());
        assert_eq!(u.to_string().parse::<RigSpec>(), Ok(u));
        let s: RigSpec = "serial:/dev/ttyUSB0?baud=115200".parse().unwrap();
        assert!(s.is_hardware());
        assert_eq!(s.to_string().parse::<RigSpec>(), Ok(s));
        assert!(
            "can:0"
                .parse::<RigSpec>()
                .unwrap_err()
                .contains("not a rig")
        );
    }
}
