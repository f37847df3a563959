//! The command line of the fault and safety knobs (`common::knob`), generated from its one
//! table: [`KnobArgs`] gives `monitor run` one option per knob with a value
//! (`--cmd-latency 2ms`), and [`AxisArgs`] gives `monitor sweep` one option per axis with the
//! values it takes (`--cmd-latency 0ms..20ms:1ms`). The names, units, help and bounds come from
//! the table, so a knob added there is an option of both without a line here.

use clap::{Arg, ArgAction, ArgMatches, Args, Command, FromArgMatches};
use common::faults::JitterKind;
use common::knob::{Kind, Knob, Spec};
use common::scenario::Scenario;

/// Parses a jitter distribution (`--jitter`): uniform on [0, scale] or exponential with mean
/// scale.
pub fn parse_jitter(s: &str) -> Result<JitterKind, String> {
    match s {
        "uniform" => Ok(JitterKind::Uniform),
        "exponential" => Ok(JitterKind::Exponential),
        _ => Err(format!("'{s}' is not one of uniform, exponential")),
    }
}

/// The option of one knob, with its earlier names as aliases.
fn option(spec: &Spec) -> Arg {
    let arg = Arg::new(spec.name)
        .long(spec.knob.flag())
        .action(ArgAction::Set)
        .help(spec.help);
    spec.aliases
        .iter()
        .fold(arg, |a, alias| a.alias(alias.replace('_', "-")))
}

/// The value name help shows: a time's `TIME`, a count's `N`, else the unit.
fn value_name(spec: &Spec) -> String {
    match spec.kind {
        Kind::Time => "TIME".to_owned(),
        Kind::Count => "N".to_owned(),
        Kind::Real => spec.unit.to_uppercase(),
    }
}

/// Sets `set` to the knobs of `knobs` given in `m` (each with its value of type `T`), in table
/// order, keeping what an earlier parse gave for the others.
fn update<T: Clone + Send + Sync + 'static>(
    set: &mut Vec<(Knob, T)>,
    knobs: impl Iterator<Item = Knob>,
    m: &ArgMatches,
) {
    for k in knobs {
        if let Some(v) = m.get_one::<T>(k.name()) {
            set.retain(|(x, _)| *x != k);
            set.push((k, v.clone()));
        }
    }
    set.sort_by_key(|(k, _)| *k);
}

/// How an axis's help names the unit of its values.
fn values_unit(spec: &Spec) -> String {
    match spec.kind {
        Kind::Time => "with a unit each (ns, us, ms, s)".to_owned(),
        Kind::Real | Kind::Count => format!("in {}", spec.unit),
    }
}

/// `monitor run`'s knob options: the knobs given, each with its value in the knob's unit, in
/// table order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct KnobArgs {
    /// The knobs given and their values.
    pub set: Vec<(Knob, f64)>,
}

impl KnobArgs {
    /// The value given for `k`.
    pub fn get(&self, k: Knob) -> Option<f64> {
        self.set.iter().find(|(x, _)| *x == k).map(|&(_, v)| v)
    }

    /// Applies every knob given to `s`, in table order; jitter knobs give a link without a
    /// jitter distribution `jitter`.
    pub fn apply(&self, s: &mut Scenario, jitter: JitterKind) {
        for &(k, v) in &self.set {
            k.apply(s, v, jitter);
        }
    }
}

impl FromArgMatches for KnobArgs {
    fn from_arg_matches(m: &ArgMatches) -> Result<Self, clap::Error> {
        let mut a = Self::default();
        a.update_from_arg_matches(m)?;
        Ok(a)
    }

    fn update_from_arg_matches(&mut self, m: &ArgMatches) -> Result<(), clap::Error> {
        update(&mut self.set, Knob::ALL.into_iter(), m);
        Ok(())
    }
}

impl Args for KnobArgs {
    fn augment_args(cmd: Command) -> Command {
        Knob::ALL.iter().fold(cmd, |cmd, &k| {
            let spec = k.spec();
            let mut arg = option(spec)
                .value_name(value_name(spec))
                .value_parser(move |s: &str| k.parse(s));
            // Two knobs set one field, and one needs the other.
            arg = match k {
                Knob::WatchdogCycles => arg.conflicts_with(Knob::Watchdog.name()),
                Knob::StallTicks => arg.requires(Knob::StallAt.name()),
                _ => arg,
            };
            cmd.arg(arg)
        })
    }

    fn augment_args_for_update(cmd: Command) -> Command {
        Self::augment_args(cmd)
    }
}

/// `monitor sweep`'s axis options: the axes given, each with the text of its values
/// (`0ms..20ms:1ms`, `1024,4096`, `-30..30:10`), in table order; `common::campaign::Values`
/// parses them.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct AxisArgs {
    /// The axes given and their values' text.
    pub set: Vec<(Knob, String)>,
}

impl FromArgMatches for AxisArgs {
    fn from_arg_matches(m: &ArgMatches) -> Result<Self, clap::Error> {
        let mut a = Self::default();
        a.update_from_arg_matches(m)?;
        Ok(a)
    }

    fn update_from_arg_matches(&mut self, m: &ArgMatches) -> Result<(), clap::Error> {
        update(&mut self.set, Knob::axes(), m);
        Ok(())
    }
}

impl Args for AxisArgs {
    fn augment_args(cmd: Command) -> Command {
        Knob::axes().fold(cmd, |cmd, k| {
            let spec = k.spec();
            cmd.arg(
                option(spec)
                    .value_name("VALUES")
                    .allow_hyphen_values(true)
                    .help(format!(
                        "{}. Values {}: a range A..B:S, a range A..B (random, lhs), a list \
                         a,b,c or one value",
                        spec.help,
                        values_unit(spec)
                    )),
            )
        })
    }

    fn augment_args_for_update(cmd: Command) -> Command {
        Self::augment_args(cmd)
    }
}

#[cfg(test)]
// Expected values here are exact by construction.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    #[command(allow_negative_numbers = true)]
    struct Run {
        #[command(flatten)]
        knobs: KnobArgs,
    }

    #[derive(Debug, Parser)]
    struct Sweep {
        #[command(flatten)]
        axes: AxisArgs,
    }

    #[test]
    fn every_knob_is_an_option_of_run_with_its_unit() {
        let r = Run::try_parse_from([
            "run",
            "--cmd-latency",
            "2500us",
            "--model-mp",
            "-10",
            "--force-limit-n",
            "20",
            "--stall-at",
            "5",
            "--stall-ticks",
            "3",
        ])
        .unwrap();
        assert_eq!(
            r.knobs.set,
            vec![
                (Knob::CmdLatency, 2.5),
                (Knob::ModelMp, -10.0),
                (Knob::ForceLimit, 20.0),
                (Knob::StallAt, 5.0),
                (Knob::StallTicks, 3.0),
            ]
        );
        for k in Knob::ALL {
            assert!(
                Run::try_parse_from(["run", &format!("--{}", k.flag()), "1ms"]).is_ok()
                    || Run::try_parse_from(["run", &format!("--{}", k.flag()), "1"]).is_ok()
                    || k == Knob::StallTicks,
                "{k}"
            );
        }
    }

    #[test]
    fn bad_values_and_bad_pairs_are_refused_naming_the_option() {
        let e = Run::try_parse_from(["run", "--cmd-latency", "2"]).unwrap_err();
        assert!(e.to_string().contains("--cmd-latency"), "{e}");
        assert!(e.to_string().contains("needs a unit"), "{e}");
        let e = Run::try_parse_from(["run", "--dropout-burst", "4.5"]).unwrap_err();
        assert!(e.to_string().contains("--dropout-burst"), "{e}");
        // What the field accepts beyond its type is the scenario's check, which names it.
        assert!(Run::try_parse_from(["run", "--dropout-prob", "2"]).is_ok());
        assert!(Run::try_parse_from(["run", "--stall-ticks", "2"]).is_err());
        assert!(
            Run::try_parse_from(["run", "--watchdog", "20ms", "--watchdog-cycles", "2"]).is_err()
        );
        assert!(Run::try_parse_from(["run", "--stall-at", "9223372036854775808"]).is_err());
    }

    #[test]
    fn axes_are_options_of_sweep_and_run_knobs_are_not() {
        let s = Sweep::try_parse_from([
            "sweep",
            "--latency",
            "0ms..2ms:1ms",
            "--quant-cpr",
            "1024,4096",
            "--model-l",
            "-30..30:10",
        ])
        .unwrap();
        assert_eq!(
            s.axes.set,
            vec![
                (Knob::MeasLatency, "0ms..2ms:1ms".to_owned()),
                (Knob::EncoderCpr, "1024,4096".to_owned()),
                (Knob::ModelL, "-30..30:10".to_owned()),
            ]
        );
        assert!(Sweep::try_parse_from(["sweep", "--watchdog", "1ms"]).is_err());
        // Each axis's help is its knob's, with its unit.
        let cmd = <Sweep as clap::CommandFactory>::command();
        for k in Knob::axes() {
            let arg = cmd
                .get_arguments()
                .find(|a| a.get_id() == k.name())
                .unwrap();
            let help = arg.get_help().unwrap().to_string();
            assert!(help.starts_with(k.spec().help), "{k}: {help}");
            assert!(help.contains(&values_unit(k.spec())), "{k}: {help}");
        }
    }
}
