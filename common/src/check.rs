//! One number checked against a rule, and the error that names the field and the rule when it
//! breaks it: the validation of every setting of the crate (the controllers' gains, the
//! observer's, the faults, the safety limits and the scenario's other fields).

use thiserror::Error;

/// A gain, reading or scenario value that breaks a rule. Names the field and the rule.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{field} = {}: {rule}", short_number(*value))]
pub struct GainError {
    /// Dotted path of the offending field, e.g. `controller.r1`.
    pub field: String,
    /// The rule it breaks, e.g. `must be > 1`.
    pub rule: &'static str,
    /// The offending value.
    pub value: f64,
}

/// A value as an error shows it: as written (`0.9`, `100000000`) up to 1e16, in exponent form
/// beyond (`1e308`, not its 309 digits).
fn short_number(v: f64) -> String {
    if v.abs() >= 1e16 {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

impl GainError {
    /// Prefixes the field path with `outer.`.
    #[must_use]
    pub fn within(mut self, outer: &str) -> Self {
        self.field = format!("{outer}.{}", self.field);
        self
    }
}

/// Checks one number against a rule, naming it on failure.
pub struct Check;

impl Check {
    /// `v` must be finite.
    pub fn finite(field: &str, v: f64) -> Result<(), GainError> {
        Self::rule(field, v, v.is_finite(), "must be a finite number")
    }
    /// `v` must be finite and above 0.
    pub fn positive(field: &str, v: f64) -> Result<(), GainError> {
        Self::finite(field, v)?;
        Self::rule(field, v, v > 0.0, "must be > 0")
    }
    /// `v` must be finite and 0 or above.
    pub fn non_negative(field: &str, v: f64) -> Result<(), GainError> {
        Self::finite(field, v)?;
        Self::rule(field, v, v >= 0.0, "must be >= 0")
    }
    /// `ok` says whether `v` keeps `rule`; if not, the error names `field`.
    pub fn rule(field: &str, v: f64, ok: bool, rule: &'static str) -> Result<(), GainError> {
        if ok {
            Ok(())
        } else {
            Err(GainError {
                field: field.to_owned(),
                rule,
                value: v,
            })
        }
    }
}

/// A live change of one parameter (a gain, the LESO's schedule or a safety limit) that cannot be
/// made: the name is unknown, the new value breaks a rule of the whole new setting, or it would
/// loosen a safety limit. Names the parameter and the problem.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParamError {
    /// Not a tunable parameter of this controller (or of the safety supervisor).
    #[error("{name}: not a tunable parameter of the {owner}; its parameters are {known}")]
    Unknown {
        /// The name given.
        name: String,
        /// Whose parameters were looked in (`hrntsmc`, `safety supervisor`, ...).
        owner: String,
        /// The names it has, comma-separated.
        known: String,
    },
    /// The new setting breaks a rule.
    #[error("{0}")]
    Invalid(GainError),
    /// The new value would loosen a safety limit.
    #[error(
        "{name} = {}: loosens the safety limit (now {}); a live change may only tighten it",
        short_number(*new),
        short_number(*old)
    )]
    Loosens {
        /// The limit.
        name: String,
        /// Its value now.
        old: f64,
        /// The value asked for.
        new: f64,
    },
    /// The safety supervisor is off: its limits are not there to change.
    #[error("{name}: the safety supervisor is disabled, so its limits cannot be changed live")]
    Disabled {
        /// The limit.
        name: String,
    },
}

impl From<GainError> for ParamError {
    fn from(e: GainError) -> Self {
        Self::Invalid(e)
    }
}
