//! The controller's own model of the plant: a model error reaches the
//! controller (and only the controller), and no error keeps every bit.

use common::control::ControllerKind;
use common::model::ModelError;
use common::scenario::Scenario;
use common::sim::simulate;

fn short(kind: ControllerKind) -> Scenario {
    let mut s = Scenario::paper(2, kind).unwrap();
    s.duration_s = 5.0;
    s
}

#[test]
fn a_zero_model_error_changes_no_bit_and_a_real_one_changes_the_run() {
    for kind in ControllerKind::ALL {
        let s = short(kind);
        let plain = simulate(&s, |_| {});
        let mut zero = s.clone();
        zero.model_error = ModelError {
            m_p_pct: 0.0,
            m_t_pct: -0.0,
            l_pct: 0.0,
        };
        zero.validate().unwrap();
        assert_eq!(simulate(&zero, |_| {}), plain, "{kind}");

        let mut off = s.clone();
        off.model_error.l_pct = 20.0;
        off.validate().unwrap();
        let mut first_u = None;
        let mut x0 = None;
        let wrong = simulate(&off, |st| {
            if st.plant.tick == 0 {
                first_u = st.output.map(|o| o.u);
                x0 = Some(st.plant.x);
            }
        });
        // The plant starts where it did: only the controller's force differs.
        assert_eq!(x0, Some(s.initial_state), "{kind}");
        let mut plain_u = None;
        simulate(&s, |st| {
            if st.plant.tick == 0 {
                plain_u = st.output.map(|o| o.u);
            }
        });
        assert_ne!(first_u, plain_u, "{kind}: the controller ignored its model");
        assert_ne!(
            wrong.indexes.eci.to_bits(),
            plain.indexes.eci.to_bits(),
            "{kind}"
        );
    }
}
