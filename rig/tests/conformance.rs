//! The conformance suite (`rig::conformance`) against every rig we have: the simulated
//! cart-pole in process, `UdpRig` talking to the emulator over loopback, `SerialRig` talking to
//! the serial emulator over a pseudo-terminal at 921 600 baud (each in lockstep and real time),
//! and real hardware when `PENDULUM_RIG` names one (skipped, with the reason printed,
//! otherwise). The tests assert signs, units, values and counts, never times.

use common::control::ControllerKind;
use common::rig::{Rig, SimRig};
use common::scenario::Scenario;
use rig::calibration::Calibration;
use rig::conformance::{self, Subject};
use rig::emulator::{Emulator, Rules};
use rig::serial_emulator::{LineFaults, SerialEmulator};
use rig::{Pacing, SerialConfig, SerialRig, UdpConfig, UdpRig};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// The paper's cart-pole at rest at the upright, without disturbance.
fn at_rest() -> Scenario {
    let mut s = Scenario::paper(1, ControllerKind::Hrntsmc).unwrap();
    s.initial_state = [0.0; 4];
    s
}

fn sim() -> Subject {
    let s = at_rest();
    let model = s.clone();
    Subject {
        name: "sim".to_owned(),
        scenario: s,
        pacing: Pacing::Lockstep,
        tolerance: 0.0,
        make: Box::new(move || Ok(Box::new(SimRig::new(&model)) as Box<dyn Rig>)),
    }
}

/// An emulator on a loopback port, served on a thread until dropped.
struct Served {
    addr: std::net::SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Served {
    fn start(s: &Scenario) -> Self {
        let rules = Rules {
            idle_timeout: Duration::from_secs(5),
            ..Rules::default()
        };
        let mut e =
            Emulator::bind("127.0.0.1:0".parse().unwrap(), s, rules).expect("binding the emulator");
        let addr = e.local_addr().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            e.serve(|| flag.load(Ordering::Relaxed)).unwrap();
        });
        Self {
            addr,
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// `UdpRig` and the emulator over loopback; the emulator is a bit-identical model, so the
/// tolerance is zero.
fn udp(pacing: Pacing) -> (Subject, Served) {
    let s = at_rest();
    let served = Served::start(&s);
    let cfg = UdpConfig::new(served.addr);
    let subject = Subject {
        name: format!("udp+emulator ({pacing:?})"),
        scenario: s,
        pacing,
        tolerance: 0.0,
        make: Box::new(move || {
            UdpRig::connect(cfg, pacing)
                .map(|r| Box::new(r) as Box<dyn Rig>)
                .map_err(|e| e.to_string())
        }),
    };
    (subject, served)
}

/// A serial emulator on a pty, served on a thread until dropped.
struct ServedSerial {
    path: String,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl ServedSerial {
    fn start(s: &Scenario) -> Self {
        let mut e = SerialEmulator::open(
            s,
            Calibration::default(),
            rig::serial::DEFAULT_BAUD,
            Duration::from_secs(5),
            Duration::from_secs(1),
            LineFaults::default(),
        )
        .expect("opening the serial emulator");
        let path = e.path().to_owned();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            e.serve(|| flag.load(Ordering::Relaxed)).unwrap();
        });
        Self {
            path,
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for ServedSerial {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// `SerialRig` and the serial emulator over a pty at 921 600 baud. The emulator's model is the
/// simulation's, seen through the counts of the default calibration (4096 counts/rev, 43 956
/// counts/m): the step response is the model's to within half a count, 0.77 mrad in x1, which
/// is 2.2 % of the step's excursion (34 mrad after 100 ticks of 2 N), and far less in x3.
fn serial(pacing: Pacing) -> (Subject, ServedSerial) {
    let s = at_rest();
    let served = ServedSerial::start(&s);
    let cfg = SerialConfig::new(&served.path, rig::serial::DEFAULT_BAUD);
    let subject = Subject {
        name: format!("serial+emulator ({pacing:?})"),
        scenario: s,
        pacing,
        tolerance: 0.03,
        make: Box::new(move || {
            SerialRig::connect(cfg.clone(), Calibration::default(), pacing)
                .map(|r| Box::new(r) as Box<dyn Rig>)
                .map_err(|e| e.to_string())
        }),
    };
    (subject, served)
}

fn check(name: &str, r: conformance::Outcome) {
    if let Err(e) = r {
        panic!("{name}: {e}");
    }
}

macro_rules! suite {
    ($($test:ident: $subject:expr => $check:expr;)*) => {$(
        #[test]
        fn $test() {
            let (mut subject, _served) = $subject;
            check(stringify!($test), $check(&mut subject));
        }
    )*};
}

fn sim_alone() -> (Subject, ()) {
    (sim(), ())
}

suite! {
    conformance_sim_signs_and_units: sim_alone() => conformance::signs_and_units;
    conformance_sim_step_response: sim_alone() => conformance::step_response;
    conformance_sim_watchdog: sim_alone() => conformance::watchdog;
    conformance_sim_limit_trips: sim_alone() => conformance::limit_trips;
    conformance_sim_timing_counts: sim_alone() => |s| conformance::timing_counts(s, 2000);
    conformance_udp_signs_and_units: udp(Pacing::Lockstep) => conformance::signs_and_units;
    conformance_udp_step_response: udp(Pacing::Lockstep) => conformance::step_response;
    conformance_udp_watchdog: udp(Pacing::Lockstep) => conformance::watchdog;
    conformance_udp_limit_trips: udp(Pacing::Lockstep) => conformance::limit_trips;
    conformance_udp_timing_counts: udp(Pacing::Lockstep) => |s| conformance::timing_counts(s, 2000);
    conformance_udp_realtime_timing_counts: udp(Pacing::Realtime) => |s| conformance::timing_counts(s, 1000);
    conformance_udp_rig_side_rules: udp(Pacing::Lockstep) => conformance::rig_side_rules;
    conformance_udp_realtime_rig_side_rules: udp(Pacing::Realtime) => conformance::rig_side_rules;
    conformance_udp_one_session_at_a_time: udp(Pacing::Lockstep) => conformance::one_session_at_a_time;
    conformance_udp_realtime_one_session_at_a_time: udp(Pacing::Realtime) => conformance::one_session_at_a_time;
    conformance_serial_signs_and_units: serial(Pacing::Lockstep) => conformance::signs_and_units;
    conformance_serial_step_response: serial(Pacing::Lockstep) => conformance::step_response;
    conformance_serial_watchdog: serial(Pacing::Lockstep) => conformance::watchdog;
    conformance_serial_limit_trips: serial(Pacing::Lockstep) => conformance::limit_trips;
    conformance_serial_timing_counts: serial(Pacing::Lockstep) => |s| conformance::timing_counts(s, 2000);
    conformance_serial_realtime_timing_counts: serial(Pacing::Realtime) => |s| conformance::timing_counts(s, 1000);
    conformance_serial_rig_side_rules: serial(Pacing::Lockstep) => conformance::rig_side_rules;
    conformance_serial_realtime_rig_side_rules: serial(Pacing::Realtime) => conformance::rig_side_rules;
    conformance_serial_one_session_at_a_time: serial(Pacing::Lockstep) => conformance::one_session_at_a_time;
    conformance_serial_realtime_one_session_at_a_time: serial(Pacing::Realtime) => conformance::one_session_at_a_time;
}

/// The same suite against the hardware named by `PENDULUM_RIG` (see `rig::conformance`).
#[test]
fn conformance_hardware() {
    let subject = match conformance::hardware_subject() {
        Ok(Some(s)) => s,
        Ok(None) => {
            eprintln!(
                "conformance_hardware: skipped: PENDULUM_RIG is not set \
                 (e.g. PENDULUM_RIG=udp://192.168.1.50:9000 PENDULUM_RIG_SCENARIO=bench.toml, \
                 or PENDULUM_RIG=serial:/dev/ttyACM0 PENDULUM_RIG_CALIBRATION=rig.toml \
                 PENDULUM_RIG_SCENARIO=bench.toml)"
            );
            return;
        }
        Err(e) => panic!("conformance_hardware: {e}"),
    };
    let mut s = subject;
    check(
        "hardware signs_and_units",
        conformance::signs_and_units(&mut s),
    );
    check("hardware step_response", conformance::step_response(&mut s));
    check("hardware watchdog", conformance::watchdog(&mut s));
    check("hardware limit_trips", conformance::limit_trips(&mut s));
    check(
        "hardware timing_counts",
        conformance::timing_counts(&mut s, 1000),
    );
    check(
        "hardware rig_side_rules",
        conformance::rig_side_rules(&mut s),
    );
    check(
        "hardware one_session_at_a_time",
        conformance::one_session_at_a_time(&mut s),
    );
}
