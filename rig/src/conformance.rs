//! The conformance suite: what every [`Rig`] must do, checked the same way for the simulated
//! cart-pole, for [`UdpRig`](crate::UdpRig) talking to `rig-emulator`, and for a real rig.
//!
//! Each check takes a [`Subject`]: a way to make a fresh rig at rest, the scenario that
//! describes it (its model parameters, its initial state, its safety limits) and the pacing
//! to drive it with. The checks drive the rig tick by tick, directly or through
//! `common::sim::PlantLoop` with its supervisor, and return what went wrong. They assert
//! signs, units, values and counts, never times.
//!
//! | check | what it asserts |
//! | --- | --- |
//! | [`signs_and_units`] | +u moves the cart towards +x3 (and -u towards -x3), turns the pendulum the way `b1` says, by the model's metres to within 25 %; the rig reports the force it applies |
//! | [`step_response`] | a force step gives the model's x1 and x3, tick by tick, within the subject's tolerance |
//! | [`watchdog`] | commands that stop after tick 9 leave the force held at tick 10 and zero from tick 11 (watchdog, 2 cycles), and the rig reports zero force |
//! | [`limit_trips`] | the track, force and fallen limits trip at the tick they are crossed, and the force is zero from then on |
//! | [`timing_counts`] | every tick is one read and one write; every reading that did not come is counted missing, every late answer counted as rejected; the recorded force of each tick is the one the rig reported applying |
//! | [`rig_side_rules`] | (a rig behind a wire) a force of no finite value is refused and the force in effect held, the state stays finite; a read 2^40 ticks ahead gets no reading and the next tick reads normally |
//! | [`one_session_at_a_time`] | (a rig behind a wire) a second PC cannot open a session while the first one's is live, and the first one's latched safe stop stays; after its `Bye` a new session opens |
//!
//! Real hardware: set `PENDULUM_RIG=udp://HOST:PORT` (or `serial:/dev/ttyACM0` with
//! `PENDULUM_RIG_CALIBRATION=rig.toml`, its counts' meaning) and `PENDULUM_RIG_SCENARIO=bench.toml`
//! (the rig's parameters, its initial state at rest, and safety limits for a bench), optionally
//! `PENDULUM_RIG_TOLERANCE` (relative, default 0.3), and run `cargo test -p pendulum-rig --test
//! conformance hardware`. See [`hardware_subject`].

// The rig must echo the very force written, and a tripped loop writes exactly zero: exact
// comparison is the point.
#![allow(clippy::float_cmp)]

use common::rig::{Reading, Rig, RigFaults, RigStats};
use common::safety::TripRule;
use common::scenario::Scenario;
use common::sim::{Command, PlantLoop, TickRecord, Timebase};
use runtime::{Pacer, Sleep, now_ns};

use crate::calibration::Calibration;
use crate::{Pacing, RigSpec};

/// The force of the sign and step tests [N]: small enough for a bench rig (0.1 s of it moves
/// the paper's cart by about 1.5 cm).
pub const TEST_FORCE_N: f64 = 2.0;
/// The length of the sign and step tests [ticks].
pub const TEST_TICKS: u64 = 100;

/// Something to check.
pub struct Subject {
    /// A name for messages.
    pub name: String,
    /// The rig's model and limits; its initial state must be a rest state.
    pub scenario: Scenario,
    /// How to drive it: lockstep for the simulation and the emulator, real time for hardware.
    pub pacing: Pacing,
    /// Relative tolerance of [`step_response`] against the model.
    pub tolerance: f64,
    /// Makes a fresh rig, at rest in the scenario's initial state.
    pub make: Box<dyn FnMut() -> Result<Box<dyn Rig>, String>>,
}

impl std::fmt::Debug for Subject {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Subject")
            .field("name", &self.name)
            .field("pacing", &self.pacing)
            .finish_non_exhaustive()
    }
}

/// The result of a check: `Err` says what broke.
pub type Outcome = Result<(), String>;

fn ensure(ok: bool, what: impl FnOnce() -> String) -> Outcome {
    if ok { Ok(()) } else { Err(what()) }
}

/// Releases ticks: at once in lockstep, on absolute 1/rate deadlines in real time.
struct Ticker(Option<Pacer>);

impl Ticker {
    fn new(s: &Subject) -> Self {
        Self((s.pacing == Pacing::Realtime).then(|| {
            Pacer::new(
                now_ns() + s.scenario.tick_ns(),
                s.scenario.tick_ns(),
                Sleep::Absolute,
            )
        }))
    }

    fn at(&self, k: u64) {
        if let Some(p) = &self.0 {
            p.wait(k);
        }
    }
}

/// Drives a fresh rig with force `u` for ticks `0..n` and returns every reading `0..=n`, and
/// the force the rig reported applying after each write `0..n` (`None`: it did not say).
fn push_reported(
    s: &mut Subject,
    u: f64,
    n: u64,
) -> Result<(Vec<Reading>, Vec<Option<f64>>), String> {
    let mut rig = (s.make)()?;
    let ticker = Ticker::new(s);
    let (mut out, mut applied) = (Vec::new(), Vec::new());
    for k in 0..n {
        ticker.at(k);
        out.push(rig.read(k));
        rig.write(k, u);
        applied.push(rig.applied());
    }
    ticker.at(n);
    out.push(rig.read(n));
    rig.write(n, 0.0);
    rig.safe_stop();
    Ok((out, applied))
}

/// [`push_reported`]'s readings.
fn push(s: &mut Subject, u: f64, n: u64) -> Result<Vec<Reading>, String> {
    push_reported(s, u, n).map(|(r, _)| r)
}

/// The model's readings for the same push, in process.
fn model(s: &Scenario, u: f64, n: u64) -> Vec<Reading> {
    let mut rig = common::rig::SimRig::new(s);
    let mut out: Vec<Reading> = (0..n)
        .map(|k| {
            let r = rig.read(k);
            rig.write(k, u);
            r
        })
        .collect();
    out.push(rig.read(n));
    out
}

/// +u moves the cart towards +x3, -u towards -x3; the pendulum turns as `b1` says; the
/// displacement is the model's to within 25 % (metres, not millimetres); the rig reports the
/// force it applies (when it reports one), after each write and in the next reading.
pub fn signs_and_units(s: &mut Subject) -> Outcome {
    for u in [TEST_FORCE_N, -TEST_FORCE_N] {
        let (got, applied) = push_reported(s, u, TEST_TICKS)?;
        for (k, a) in applied.iter().enumerate() {
            ensure(a.is_none_or(|a| a == u), || {
                format!(
                    "{}: tick {k}: the rig reports applying {a:?} N, {u} N was written",
                    s.name
                )
            })?;
        }
        let want = model(&s.scenario, u, TEST_TICKS);
        let (first, last) = (got[0], got[got.len() - 1]);
        let (m0, m1) = (want[0], want[want.len() - 1]);
        let dx3 = last.x[2] - first.x[2];
        let model_dx3 = m1.x[2] - m0.x[2];
        ensure(dx3.signum() == u.signum(), || {
            format!("{}: a force of {u} N moved the cart by {dx3} m", s.name)
        })?;
        ensure((last.x[3] - first.x[3]).signum() == u.signum(), || {
            format!(
                "{}: a force of {u} N gave the cart the velocity {} m/s",
                s.name, last.x[3]
            )
        })?;
        let model_dx2 = m1.x[1] - m0.x[1];
        ensure(
            (last.x[1] - first.x[1]).signum() == model_dx2.signum(),
            || {
                format!(
                    "{}: a force of {u} N turned the pendulum at {} rad/s, the model at {model_dx2}",
                    s.name,
                    last.x[1] - first.x[1]
                )
            },
        )?;
        ensure(((dx3 - model_dx3) / model_dx3).abs() <= 0.25, || {
            format!(
                "{}: a force of {u} N for {TEST_TICKS} ticks moved the cart {dx3} m, the model \
                 {model_dx3} m: check the units (m, N) and the scaling",
                s.name
            )
        })?;
        for (k, r) in got.iter().enumerate().skip(1) {
            ensure(r.force.is_nan() || r.force == u, || {
                format!(
                    "{}: tick {k}: the rig reports {} N, {u} N was written",
                    s.name, r.force
                )
            })?;
        }
    }
    Ok(())
}

/// A force step gives the model's x1 and x3, tick by tick, within the subject's tolerance
/// (relative to the model's largest excursion).
pub fn step_response(s: &mut Subject) -> Outcome {
    let got = push(s, TEST_FORCE_N, TEST_TICKS)?;
    let want = model(&s.scenario, TEST_FORCE_N, TEST_TICKS);
    for ch in [0, 2] {
        let scale = want.iter().map(|r| r.x[ch].abs()).fold(1e-9, f64::max);
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            let err = (g.x[ch] - w.x[ch]).abs() / scale;
            ensure(g.is_valid(ch) && err <= s.tolerance, || {
                format!(
                    "{}: tick {k}: x{} = {} (valid {}), the model says {}: {err:.3e} of the \
                     excursion, tolerance {}",
                    s.name,
                    ch + 1,
                    g.x[ch],
                    g.is_valid(ch),
                    w.x[ch],
                    s.tolerance
                )
            })?;
        }
    }
    Ok(())
}

/// A supervised run: the loop's records, its trip, the rig's counters, and the force the rig
/// reported at each tick's read (NaN when it does not say).
struct Run {
    rec: Vec<TickRecord>,
    trip: Option<common::safety::Trip>,
    stats: RigStats,
    reported: Vec<f64>,
}

/// Runs a `PlantLoop` around a fresh rig for `ticks`, answering measurement `k` with `u(k)`
/// (`None`: no answer).
fn supervised(
    s: &mut Subject,
    scenario: &Scenario,
    ticks: u64,
    u: impl Fn(u64) -> Option<f64>,
) -> Result<Run, String> {
    let rig = (s.make)()?;
    let timebase = match s.pacing {
        Pacing::Lockstep => Timebase::Ticks,
        Pacing::Realtime => Timebase::Nanos,
    };
    let mut plant = PlantLoop::with_rig(scenario, rig, timebase);
    let ticker = Ticker::new(s);
    let (mut rec, mut reported) = (Vec::new(), Vec::new());
    for k in 0..ticks {
        ticker.at(k);
        let now = if timebase == Timebase::Ticks {
            k
        } else {
            now_ns()
        };
        plant.sense_at(now);
        reported.push(plant.last_reading().force);
        while let Some(m) = plant.deliver_at(now) {
            if let Some(u) = u(m.seq) {
                let c = Command {
                    answers: m.seq,
                    u,
                    missed: false,
                };
                plant.submit_at(c, now);
            }
        }
        rec.push(plant.finish_tick_at(now));
    }
    plant.shut_down();
    Ok(Run {
        rec,
        trip: plant.trip(),
        stats: plant.rig().stats(),
        reported,
    })
}

/// The rig reports zero force (or does not say) at every read after `trip_tick`: a read
/// reports the force written at the tick before.
fn zero_reported(s: &Subject, run: &Run, trip_tick: u64) -> Outcome {
    for (k, f) in run.reported.iter().enumerate().skip(trip_tick as usize + 1) {
        ensure(f.is_nan() || *f == 0.0, || {
            format!("{}: tick {k}: the rig reports {f} N after the trip", s.name)
        })?;
    }
    Ok(())
}

/// Commands at ticks 0-9 (ten in a row: the watchdog arms) that then stop leave the force held
/// at tick 10 and zero from tick 11 on (a watchdog of 2 ticks), with the trip named `watchdog` at
/// tick 11; the rig then reports zero force.
pub fn watchdog(s: &mut Subject) -> Outcome {
    let mut scenario = s.scenario.clone();
    scenario.safety.watchdog = std::time::Duration::from_nanos(2 * scenario.tick_ns());
    let held = TEST_FORCE_N / 4.0;
    let run = supervised(s, &scenario, 20, |k| (k < 10).then_some(held))?;
    let trip = run
        .trip
        .ok_or_else(|| format!("{}: the watchdog did not trip", s.name))?;
    ensure((trip.rule, trip.tick) == (TripRule::Watchdog, 11), || {
        format!(
            "{}: tripped {trip:?}, expected the watchdog at tick 11",
            s.name
        )
    })?;
    ensure(run.rec[10].u_applied == held, || {
        format!(
            "{}: tick 10 applied {} N, not the held force",
            s.name, run.rec[10].u_applied
        )
    })?;
    ensure(run.rec[11..].iter().all(|r| r.u_applied == 0.0), || {
        format!("{}: a force was applied after the trip", s.name)
    })?;
    zero_reported(s, &run, 11)
}

/// The track, force and fallen limits trip at the tick they are crossed; the force is zero
/// from then on.
pub fn limit_trips(s: &mut Subject) -> Outcome {
    let x0 = s.scenario.initial_state;
    // Track: a narrow track around the start, and a push towards +x3.
    let mut narrow = s.scenario.clone();
    narrow.safety.track_m = [x0[2] - 0.002, x0[2] + 0.002];
    let run = supervised(s, &narrow, 200, |_| Some(TEST_FORCE_N))?;
    let rec = &run.rec;
    let trip = run
        .trip
        .ok_or_else(|| format!("{}: the track limit did not trip", s.name))?;
    ensure(trip.rule == TripRule::Track, || {
        format!("{}: tripped {trip:?}, expected track", s.name)
    })?;
    let t = trip.tick as usize;
    ensure(
        rec[t].x[2] > x0[2] + 0.002 && rec[t - 1].x[2] <= x0[2] + 0.002,
        || {
            format!(
                "{}: the track tripped at tick {t} with x3 = {} (before: {})",
                s.name,
                rec[t].x[2],
                rec[t - 1].x[2]
            )
        },
    )?;
    ensure(rec[t..].iter().all(|r| r.u_applied == 0.0), || {
        format!("{}: a force was applied after the track trip", s.name)
    })?;
    zero_reported(s, &run, trip.tick)?;
    // Force: one command beyond the limit at tick 5.
    let limit = s.scenario.safety.force_limit_n;
    let scenario = s.scenario.clone();
    let run = supervised(s, &scenario, 10, |k| {
        Some(if k == 5 {
            limit * 1.1
        } else {
            TEST_FORCE_N / 4.0
        })
    })?;
    let trip = run.trip;
    ensure(
        trip.is_some_and(|t| (t.rule, t.tick) == (TripRule::Force, 5)),
        || format!("{}: tripped {trip:?}, expected force at tick 5", s.name),
    )?;
    ensure(
        run.rec.iter().all(|r| r.u_applied.abs() <= limit)
            && run.reported.iter().all(|f| f.is_nan() || f.abs() <= limit),
        || format!("{}: a force beyond the limit reached the rig", s.name),
    )?;
    zero_reported(s, &run, 5)?;
    // Fallen: only for a rig that starts near the upright.
    if x0[0].abs().to_degrees() < 10.0 {
        let mut tight = s.scenario.clone();
        tight.safety.fallen_angle_deg = x0[0].abs().to_degrees() + 0.2;
        let run = supervised(s, &tight, 300, |_| Some(TEST_FORCE_N))?;
        let rec = &run.rec;
        let trip = run
            .trip
            .ok_or_else(|| format!("{}: the fallen limit did not trip", s.name))?;
        ensure(trip.rule == TripRule::Fallen, || {
            format!("{}: tripped {trip:?}, expected fallen", s.name)
        })?;
        let t = trip.tick as usize;
        ensure(
            rec[t].x[0].abs().to_degrees() > tight.safety.fallen_angle_deg,
            || {
                format!(
                    "{}: fallen at tick {t} with x1 = {} rad",
                    s.name, rec[t].x[0]
                )
            },
        )?;
    }
    Ok(())
}

/// Every tick is one read and one write; in lockstep no reading goes missing; every reading
/// that did not come in time is counted missing, and every late answer is counted rejected
/// (as out of order), so that nothing is silent.
pub fn timing_counts(s: &mut Subject, ticks: u64) -> Outcome {
    let scenario = s.scenario.clone();
    let run = supervised(s, &scenario, ticks, |_| Some(0.0))?;
    let (rec, stats) = (&run.rec, run.stats);
    ensure(rec.len() as u64 == ticks, || {
        format!("{}: {} records", s.name, rec.len())
    })?;
    // The loop's safe stop at the end writes one more zero, unless a trip (in real time: a
    // link lost on a loaded machine) already stopped the rig.
    let last_zero = u64::from(run.trip.is_none());
    ensure(
        stats.reads == ticks && stats.writes == ticks + last_zero,
        || {
            format!(
                "{}: {ticks} ticks gave {stats:?} (trip {:?})",
                s.name, run.trip
            )
        },
    )?;
    let invalid = rec.iter().filter(|r| r.sensed.valid == 0).count() as u64;
    ensure(invalid == stats.missing, || {
        format!(
            "{}: {invalid} ticks had no valid channel, the rig counted {} missing",
            s.name, stats.missing
        )
    })?;
    let r = stats.rejected;
    ensure(
        r.malformed + r.truncated + r.wrong_version + r.bad_checksum + r.foreign == 0,
        || format!("{}: packets were damaged on a clean link: {r:?}", s.name),
    )?;
    ensure(
        r.out_of_order + r.duplicate <= stats.missing + stats.retransmits + stats.unconfirmed,
        || {
            format!(
                "{}: more late answers ({r:?}) than missing readings, re-sends and unconfirmed \
                 writes ({stats:?})",
                s.name
            )
        },
    )?;
    ensure(stats.refused.total() == 0, || {
        format!("{}: the rig refused commands of 0 N: {stats:?}", s.name)
    })?;
    // The recorded force is the one the rig reported applying: the next reading's, when both
    // said; every record without a report is an unconfirmed write (the loop's last zero may be
    // one more).
    for (k, w) in rec.windows(2).enumerate() {
        let next = run.reported[k + 1];
        ensure(
            w[0].u_unreported || next.is_nan() || w[0].u_applied == next,
            || {
                format!(
                    "{}: tick {k}: {} N recorded as applied, the rig reports {next} N at the next read",
                    s.name, w[0].u_applied
                )
            },
        )?;
    }
    let unreported = rec.iter().filter(|r| r.u_unreported).count() as u64;
    ensure(
        unreported <= stats.unconfirmed && stats.unconfirmed <= unreported + 1,
        || {
            format!(
                "{}: {unreported} records without the rig's applied force, {} unconfirmed writes",
                s.name, stats.unconfirmed
            )
        },
    )?;
    if s.pacing == Pacing::Lockstep {
        ensure(
            stats.missing == 0 && stats.unconfirmed == 0 && run.trip.is_none(),
            || {
                format!(
                    "{}: lockstep lost {} readings and {} answers to writes (trip {:?})",
                    s.name, stats.missing, stats.unconfirmed, run.trip
                )
            },
        )?;
    }
    Ok(())
}

/// For a rig behind a wire (the emulator, hardware): what the rig refuses by its own rules,
/// whatever its PC sends. A force of no finite value (NaN, +inf, -inf) is not applied: the rig
/// keeps the force in effect and reports it, and its state stays finite; a read of a tick 2^40
/// ahead gets no reading (counted missing), and the next tick reads normally. (A force beyond
/// the rig's limit is not tried here: on a bench it would push the cart with the motor's full
/// force for a tick; `rig/tests/wire.rs` checks the emulator's clamp.)
pub fn rig_side_rules(s: &mut Subject) -> Outcome {
    let mut rig = (s.make)()?;
    let ticker = Ticker::new(s);
    let held = TEST_FORCE_N / 4.0;
    let finite = |r: &Reading| r.x.iter().all(|v| v.is_finite());
    ticker.at(0);
    rig.read(0);
    rig.write(0, held);
    let mut k = 0;
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        k += 1;
        ticker.at(k);
        let r = rig.read(k);
        rig.write(k, bad);
        let applied = rig.applied();
        ensure(finite(&r) && applied.is_none_or(|a| a == held), || {
            format!(
                "{}: tick {k}: after a force of {bad} N the rig reports applying {applied:?} N \
                 (held: {held} N), state {:?}",
                s.name, r.x
            )
        })?;
    }
    k += 1;
    ticker.at(k);
    let r = rig.read(k);
    ensure(finite(&r) && (r.force.is_nan() || r.force == held), || {
        format!(
            "{}: tick {k}: after forces of no finite value the rig reports {} N (held: {held} \
             N), state {:?}",
            s.name, r.force, r.x
        )
    })?;
    let before = rig.stats();
    let far = rig.read(k + (1 << 40));
    ensure(
        far.valid == 0 && rig.stats().missing == before.missing + 1,
        || {
            format!(
                "{}: a read of tick {} (2^40 ahead) gave {far:?}, counts {:?}",
                s.name,
                k + (1 << 40),
                rig.stats()
            )
        },
    )?;
    let (k, r) = read_valid(rig.as_mut(), &ticker, k + 1);
    ensure(r.valid != 0 && finite(&r), || {
        format!(
            "{}: tick {k}: after the far read the rig read {r:?}, counts {:?}",
            s.name,
            rig.stats()
        )
    })?;
    rig.write(k, 0.0);
    rig.safe_stop();
    Ok(())
}

/// Reads ticks from `k` on until a reading arrives (in real time one may be late on a loaded
/// machine), at most [`TEST_TICKS`] of them: the tick and the reading (the last, invalid one if
/// none came).
fn read_valid(rig: &mut dyn Rig, ticker: &Ticker, k: u64) -> (u64, Reading) {
    let mut last = (k, Reading::MISSING);
    for t in k..k + TEST_TICKS {
        ticker.at(t);
        last = (t, rig.read(t));
        if last.1.valid != 0 {
            break;
        }
    }
    last
}

/// For a rig behind a wire: one PC at a time. While a session is live (its safe stop latched),
/// a second PC's session is refused, and the first session goes on with its safe state; after
/// the first PC's `Bye` (dropping its driver) a new session opens, out of the safe state.
pub fn one_session_at_a_time(s: &mut Subject) -> Outcome {
    let mut first = (s.make)()?;
    let ticker = Ticker::new(s);
    ticker.at(0);
    first.read(0);
    first.write(0, TEST_FORCE_N / 4.0);
    first.safe_stop();
    let second = (s.make)();
    ensure(second.is_err(), || {
        format!(
            "{}: a second PC opened a session while the first one's was live",
            s.name
        )
    })?;
    let (_, r) = read_valid(first.as_mut(), &ticker, 1);
    ensure(
        r.valid != 0
            && (r.force.is_nan() || r.force == 0.0)
            && first.faults().contains(RigFaults::SAFE_STATE),
        || {
            format!(
                "{}: after the refused takeover the first session read {r:?}, faults {}",
                s.name,
                first.faults().names()
            )
        },
    )?;
    drop(first);
    let mut next = (s.make)()
        .map_err(|e| format!("{}: no new session after the first one's Bye: {e}", s.name))?;
    let (_, r) = read_valid(next.as_mut(), &Ticker::new(s), 0);
    ensure(r.valid != 0 && !next.faults().any(), || {
        format!(
            "{}: a new session read {r:?}, faults {}",
            s.name,
            next.faults().names()
        )
    })?;
    next.safe_stop();
    Ok(())
}

/// The subject named by `PENDULUM_RIG` (a rig spec, e.g. `udp://192.168.1.50:9000` or
/// `serial:/dev/ttyACM0`) with the scenario file `PENDULUM_RIG_SCENARIO` (and, for a serial rig,
/// its calibration `PENDULUM_RIG_CALIBRATION`), driven in real time; `None` when `PENDULUM_RIG`
/// is unset (the caller skips, saying why).
pub fn hardware_subject() -> Result<Option<Subject>, String> {
    let Ok(spec) = std::env::var("PENDULUM_RIG") else {
        return Ok(None);
    };
    let spec: RigSpec = spec.parse().map_err(|e| format!("PENDULUM_RIG: {e}"))?;
    let path = std::env::var("PENDULUM_RIG_SCENARIO")
        .map_err(|_| "PENDULUM_RIG_SCENARIO must name the rig's scenario file".to_owned())?;
    let scenario = runtime::load_scenario(std::path::Path::new(&path))
        .map_err(|e| format!("PENDULUM_RIG_SCENARIO: {e}"))?;
    let tolerance = match std::env::var("PENDULUM_RIG_TOLERANCE") {
        Ok(t) => t
            .parse()
            .map_err(|_| format!("PENDULUM_RIG_TOLERANCE = '{t}': not a number"))?,
        Err(_) => 0.3,
    };
    if !spec.is_hardware() {
        return Err(
            "PENDULUM_RIG must name a real rig (udp://HOST:PORT or serial:PATH), not sim"
                .to_owned(),
        );
    }
    let calibration = match std::env::var("PENDULUM_RIG_CALIBRATION") {
        Ok(p) => Some(
            Calibration::load(std::path::Path::new(&p))
                .map_err(|e| format!("PENDULUM_RIG_CALIBRATION: {e:#}"))?,
        ),
        Err(_) if spec.needs_calibration() => {
            return Err(format!(
                "PENDULUM_RIG_CALIBRATION must name the calibration (rig.toml) of {spec}"
            ));
        }
        Err(_) => None,
    };
    if let Some(c) = &calibration {
        c.check_scenario(&scenario.safety)
            .map_err(|e| format!("PENDULUM_RIG_SCENARIO: {e}"))?;
    }
    Ok(Some(Subject {
        name: format!("hardware at {spec}"),
        scenario,
        pacing: Pacing::Realtime,
        tolerance,
        make: Box::new(move || {
            spec.connect(Pacing::Realtime, calibration.as_ref())
                .map_err(|e| format!("{e:#}"))
        }),
    }))
}
