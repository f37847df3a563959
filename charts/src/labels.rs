//! Numbers as the charts write them on their axes, and the sweep's result files beside its
//! heat maps: [`tick_label`] on a time or value axis, [`duration_label`] for a latency, [`sig`]
//! for a result (the colour bar of a heat map, the sweep's summary), [`tidy`] for an axis value
//! (a heat map's levels).

/// The power of ten of `v`'s leading digit, or how `v` is written if it has none: `-` when it
/// is not a number, `0` when it is 0.
fn decade(v: f64) -> Result<f64, String> {
    if !v.is_finite() {
        Err("-".into())
    } else if v == 0.0 {
        Err("0".into())
    } else {
        Ok(v.abs().log10().floor())
    }
}

/// A number with four significant digits, for reading.
pub fn sig(v: f64) -> String {
    let e = match decade(v) {
        Ok(e) => e,
        Err(written) => return written,
    };
    if (-3.0..5.0).contains(&e) {
        let decimals = (3.0 - e).max(0.0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.3e}")
    }
}

/// A value with at most six significant digits and no trailing zeros, for
/// axis values (0.0015, 10, 2e-5).
pub fn tidy(v: f64) -> String {
    let e = match decade(v) {
        Ok(e) => e,
        Err(written) => return written,
    };
    if !(-4.0..6.0).contains(&e) {
        let t = format!("{v:.5e}");
        let (m, x) = t.split_once('e').unwrap_or((&t, "0"));
        let m = m.trim_end_matches('0').trim_end_matches('.');
        return format!("{m}e{x}");
    }
    let decimals = (5.0 - e).max(0.0) as usize;
    let t = format!("{v:.decimals$}");
    if t.contains('.') {
        t.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        t
    }
}

/// A tick label on an axis spanning `span`: as many decimals as a tenth of the
/// span needs, without trailing zeros or "-0".
pub fn tick_label(v: f64, span: f64) -> String {
    let decimals = (2.0 - span.log10().floor()).clamp(0.0, 6.0) as usize;
    let s = format!("{v:.decimals$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        &s
    };
    if s == "-0" {
        "0".to_owned()
    } else {
        s.to_owned()
    }
}

/// A latency given in microseconds, in the unit that reads best: `500 ns`, `10 us`, `2.5 ms`.
pub fn duration_label(us: f64) -> String {
    let (v, unit) = if us >= 1_000.0 {
        (us / 1_000.0, "ms")
    } else if us >= 1.0 {
        (us, "us")
    } else {
        (us * 1_000.0, "ns")
    };
    let s = format!("{v:.2}");
    format!("{} {unit}", s.trim_end_matches('0').trim_end_matches('.'))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_and_duration_labels() {
        assert_eq!(tick_label(-0.0001, 0.5), "0");
        assert_eq!(tick_label(0.150, 0.5), "0.15");
        assert_eq!(tick_label(40.0, 100.0), "40");
        assert_eq!(duration_label(1000.0), "1 ms");
        assert_eq!(duration_label(12.5), "12.5 us");
        assert_eq!(duration_label(0.1), "100 ns");
        assert_eq!(duration_label(2500.0), "2.5 ms");
    }

    #[test]
    fn four_significant_digits_and_tidy_axis_values() {
        let significant = [
            (1234.5678, "1235"),
            (0.5, "0.5000"),
            (1e6, "1.000e6"),
            (0.0, "0"),
            (f64::NAN, "-"),
        ];
        for (v, written) in significant {
            assert_eq!(sig(v), written, "{v}");
        }
        let axis = [
            (0.0015, "0.0015"),
            (10.0, "10"),
            (2e-5, "2e-5"),
            (-0.0, "0"),
            (f64::INFINITY, "-"),
        ];
        for (v, written) in axis {
            assert_eq!(tidy(v), written, "{v}");
        }
    }
}
