//! The HRNTSMC of cases 1-2, fixed at its reproduced values, and their
//! agreement with Tables 3-4 of the paper.
//!
//! The pinned values were measured with the paper-notes readings (the
//! defaults) by `cargo run --release -p monitor -- paper`. A change to the
//! model, the controller or the readings that moves them must update this
//! file and `docs/paper-reproduction.md` together.

use common::control::ControllerKind;
use common::scenario::Scenario;
use common::sim::simulate;

struct Expect {
    case: u8,
    /// Reproduced: IAE x1, IAE x3, ECI, AICE@100ms, AICE@1ms.
    ours: [f64; 5],
    /// Published: IAE x1, IAE x3, ECI, AICE (Tables 3 and 4).
    paper: [f64; 4],
}

const EXPECT: [Expect; 2] = [
    Expect {
        case: 1,
        ours: [
            2.197_895_260_5e-2,
            4.556_794_953_5e-2,
            2.168_863_487_2e-1,
            5.769_492_494_9e-2,
            3.801_456_597_4e-3,
        ],
        paper: [0.0217, 0.0448, 0.2156, 0.0605],
    },
    Expect {
        case: 2,
        ours: [
            2.603_897_275_8e-2,
            5.512_107_343_6e-2,
            2.637_694_793_1e-1,
            6.239_609_182_8e-2,
            8.383_966_093_8e-4,
        ],
        paper: [0.0263, 0.0555, 0.2672, 0.0629],
    },
];

fn run(case: u8) -> [f64; 5] {
    let s = Scenario::paper(case, ControllerKind::Hrntsmc).unwrap();
    let r = simulate(&s, |_| {});
    assert!(r.stats.stable, "case {case} fell");
    let i = r.indexes;
    [i.iae_x1, i.iae_x3, i.eci, i.aice_100ms, i.aice_1ms]
}

#[test]
fn hrntsmc_cases_1_2_hold_their_reproduced_values() {
    for e in &EXPECT {
        let got = run(e.case);
        for (name, (g, w)) in ["iae_x1", "iae_x3", "eci", "aice_100ms", "aice_1ms"]
            .iter()
            .zip(got.iter().zip(e.ours))
        {
            assert!(
                ((g - w) / w).abs() < 1e-6,
                "case {} {name}: got {g:.10e}, pinned {w:.10e}",
                e.case
            );
        }
    }
}

#[test]
fn hrntsmc_cases_1_2_agree_with_tables_3_4_within_five_percent() {
    for e in &EXPECT {
        let got = run(e.case);
        for (name, (g, p)) in ["iae_x1", "iae_x3", "eci", "aice(100ms)"]
            .iter()
            .zip(got.iter().zip(e.paper))
        {
            let dev = (g - p) / p;
            assert!(
                dev.abs() < 0.05,
                "case {} {name}: {g:.4} vs paper {p:.4} ({:+.1}%)",
                e.case,
                dev * 100.0
            );
        }
    }
}

#[test]
fn aice_at_1ms_is_far_below_the_published_100ms_reading() {
    // paper-notes: on the 1 ms samples the HRNTSMC's AICE is about 15-80 times smaller.
    for e in &EXPECT {
        let got = run(e.case);
        let ratio = got[3] / got[4];
        assert!(
            (10.0..100.0).contains(&ratio),
            "case {}: ratio {ratio}",
            e.case
        );
    }
}
