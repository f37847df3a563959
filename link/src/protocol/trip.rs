//! The events that report a safety trip ([`trip_event`], read back by [`trip_of`] and
//! [`trip_detail`]) or a stall of the real-time plant ([`stall_event`]).

use common::safety::{Trip, TripRule};

use crate::msg::{RunEvent, RunEventKind};

/// The event that reports `trip`: kind [`RunEventKind::Trip`], `value` = the tick, `t_ns` its
/// plant time, text `"<rule> at tick <tick>: <what>"` (the rule's name first, so that
/// [`trip_of`] can read it back).
pub fn trip_event(trip: &Trip, t_ns: u64) -> RunEvent {
    let mut e = RunEvent::new(
        RunEventKind::Trip,
        &format!("{} at tick {}: {}", trip.rule, trip.tick, trip.describe()),
    );
    e.value = trip.tick;
    e.t_ns = t_ns;
    e
}

/// The event that reports a stall of the real-time plant (`common::sim::PlantLoop::stall`),
/// which woke `woke_late_ns` late: kind [`RunEventKind::Stall`], `value` = the stalled ticks,
/// `t_ns` = the first one's plant time, and a text saying how late it woke, how many ticks it
/// passed, the force it held and where the pendulum went
/// (`"woke 302.4 ms late: 302 ticks stalled at 3.112 s, held 1.25 N, angle 0.012 -> 0.090 rad"`).
pub fn stall_event(st: &common::sim::StallRecord, woke_late_ns: u64, tick_ns: u64) -> RunEvent {
    let t_ns = st.first_tick * tick_ns;
    let mut e = RunEvent::new(
        RunEventKind::Stall,
        &format!(
            "woke {:.1} ms late: {} ticks stalled at {:.3} s, held {:.2} N, angle {:.3} -> {:.3} rad",
            woke_late_ns as f64 * 1e-6,
            st.ticks,
            t_ns as f64 * 1e-9,
            st.held_u,
            st.x_first[0],
            st.x_last[0],
        ),
    );
    e.value = st.ticks;
    e.t_ns = t_ns;
    e
}

/// The trip an event reports: its rule, tick and text; `None` if it is not a trip event.
pub fn trip_of(e: &RunEvent) -> Option<(TripRule, u64, String)> {
    if e.event_kind() != Some(RunEventKind::Trip) {
        return None;
    }
    let text = e.text_str();
    let rule = TripRule::from_name(text.split_whitespace().next()?)?;
    Some((rule, e.value, text.to_owned()))
}

/// What a trip event's text (`watchdog at tick 5099: no fresh command for 100 ms`) says after
/// its rule and tick: `no fresh command for 100 ms` (the whole text if it has no such head).
pub fn trip_detail(text: &str) -> &str {
    text.split_once(": ").map_or(text, |(_, detail)| detail)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trip_event_names_its_rule_and_tick() {
        let trip = Trip {
            rule: TripRule::Watchdog,
            tick: 2975,
            value: 2.0,
        };
        let e = trip_event(&trip, 2_975_000_000);
        let (rule, tick, text) = trip_of(&e).unwrap();
        assert_eq!((rule, tick), (TripRule::Watchdog, 2975));
        assert!(text.starts_with("watchdog at tick 2975: "), "{text}");
        assert_eq!(
            trip_of(&RunEvent::new(RunEventKind::Stop, "watchdog")),
            None
        );
    }
}
