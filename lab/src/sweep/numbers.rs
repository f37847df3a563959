//! Numbers as the sweep's files and maps write them: [`sig`] for results, [`tidy`] for axis
//! values.

/// A number with four significant digits, for reading.
pub fn sig(v: f64) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let e = v.abs().log10().floor();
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
    if !v.is_finite() {
        return "-".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let e = v.abs().log10().floor();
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
