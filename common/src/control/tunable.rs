//! The controllers' tunable parameters, by name: every gain of [`ChsmcGains`], [`HntsmcGains`]
//! and [`HrntsmcGains`] (the HRNTSMC's LESO schedule of eq 36 as `schedule.r_max` and
//! `schedule.t_ramp`), their values in a [`Gains`], and [`Gains::with_param`], the gains with
//! one of them changed and the whole new set validated. A controller takes new gains through
//! [`Controller::retune`](super::Controller::retune), which keeps its state.

use super::{ChsmcGains, Gains, HntsmcGains, HrntsmcGains};
use crate::check::ParamError;

/// Each gains type's tunable fields, by name, in field order.
macro_rules! tunable {
    ($ty:ty { $($name:literal => $($field:ident).+),* $(,)? }) => {
        impl $ty {
            /// The names of its tunable parameters, in field order.
            pub const PARAMS: &'static [&'static str] = &[$($name),*];

            /// The field named `name`.
            fn param_mut(&mut self, name: &str) -> Option<&mut f64> {
                match name {
                    $($name => Some(&mut self.$($field).+),)*
                    _ => None,
                }
            }
        }
    };
}

tunable!(ChsmcGains {
    "gamma1" => gamma1,
    "gamma3" => gamma3,
    "alpha" => alpha,
    "kappa2" => kappa2,
});

tunable!(HntsmcGains {
    "gamma1" => gamma1,
    "r1" => r1,
    "gamma3" => gamma3,
    "r3" => r3,
    "alpha" => alpha,
    "kappa1" => kappa1,
    "kappa2" => kappa2,
});

tunable!(HrntsmcGains {
    "k1" => k1,
    "gamma1" => gamma1,
    "r1" => r1,
    "gamma2" => gamma2,
    "r2" => r2,
    "k2" => k2,
    "gamma3" => gamma3,
    "r3" => r3,
    "gamma4" => gamma4,
    "r4" => r4,
    "alpha" => alpha,
    "kappa1" => kappa1,
    "kappa2" => kappa2,
    "a1" => a1,
    "a2" => a2,
    "a3" => a3,
    "a4" => a4,
    "a5" => a5,
    "a6" => a6,
    "schedule.r_max" => schedule.r_max,
    "schedule.t_ramp" => schedule.t_ramp,
});

impl Gains {
    /// The names of the controller's tunable parameters, in field order.
    pub fn param_names(&self) -> &'static [&'static str] {
        match self {
            Self::Chsmc(_) => ChsmcGains::PARAMS,
            Self::Hntsmc(_) => HntsmcGains::PARAMS,
            Self::Hrntsmc(_) => HrntsmcGains::PARAMS,
        }
    }

    fn param_mut(&mut self, name: &str) -> Option<&mut f64> {
        match self {
            Self::Chsmc(g) => g.param_mut(name),
            Self::Hntsmc(g) => g.param_mut(name),
            Self::Hrntsmc(g) => g.param_mut(name),
        }
    }

    /// The value of the parameter `name`; `None` if the controller has none of that name.
    pub fn param(&self, name: &str) -> Option<f64> {
        let mut g = *self;
        g.param_mut(name).map(|v| *v)
    }

    /// Every tunable parameter and its value, in field order.
    pub fn params(&self) -> Vec<(&'static str, f64)> {
        self.param_names()
            .iter()
            .filter_map(|&n| Some((n, self.param(n)?)))
            .collect()
    }

    /// These gains with the parameter `name` set to `value`, the whole new set validated
    /// ([`Gains::validate`]: a new `a3` must still keep the LESO Hurwitz with the `a1` and `a2`
    /// in force, say).
    pub fn with_param(&self, name: &str, value: f64) -> Result<Self, ParamError> {
        let mut g = *self;
        let Some(field) = g.param_mut(name) else {
            return Err(ParamError::Unknown {
                name: name.to_owned(),
                owner: self.kind().name().to_owned(),
                known: self.param_names().join(", "),
            });
        };
        *field = value;
        g.validate()?;
        Ok(g)
    }
}

#[cfg(test)]
// Values are copied in and out: exact comparison is the point.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    #[test]
    fn every_name_reads_and_writes_its_own_field() {
        for g in [
            Gains::Chsmc(ChsmcGains::TABLE1),
            Gains::Hntsmc(HntsmcGains::TABLE1),
            Gains::Hrntsmc(HrntsmcGains::TABLE1),
        ] {
            let params = g.params();
            assert_eq!(params.len(), g.param_names().len());
            for (name, value) in params {
                // A small change that keeps every rule (r in (1, 2), r2 in (0, 1), Hurwitz).
                let new = value * 0.999;
                let changed = g.with_param(name, new).unwrap();
                assert_eq!(changed.param(name), Some(new), "{name}");
                // No other field moved.
                for (other, v) in g.params() {
                    if other != name {
                        assert_eq!(changed.param(other), Some(v), "{name} moved {other}");
                    }
                }
            }
        }
        assert_eq!(
            Gains::Hrntsmc(HrntsmcGains::TABLE1).param("schedule.r_max"),
            Some(10.0)
        );
    }

    #[test]
    fn a_change_is_validated_with_the_whole_set_and_names_the_field() {
        let g = Gains::Hrntsmc(HrntsmcGains::TABLE1);
        let e = g.with_param("r1", 0.5).unwrap_err();
        assert_eq!(e.to_string(), "r1 = 0.5: must be > 1");
        // a3 = 10 > a1*a2 = 9: the LESO would not be Hurwitz.
        let e = g.with_param("a3", 10.0).unwrap_err();
        assert!(e.to_string().starts_with("a3 = 10: must be < a1*a2"), "{e}");
        let e = g.with_param("schedule.r_max", -1.0).unwrap_err();
        assert_eq!(e.to_string(), "schedule.r_max = -1: must be > 0");
        let e = g.with_param("k9", 1.0).unwrap_err();
        assert!(
            e.to_string().starts_with(
                "k9: not a tunable parameter of the hrntsmc; its parameters are k1, gamma1"
            ),
            "{e}"
        );
        let e = Gains::Chsmc(ChsmcGains::TABLE1)
            .with_param("k1", 1.0)
            .unwrap_err();
        assert!(e.to_string().contains("of the chsmc"), "{e}");
    }
}
