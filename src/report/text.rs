//! Text shared by the tables and the figures: HTML escaping and the report's number format.

/// Three significant digits (more for large numbers), no exponent for usual magnitudes.
pub(super) fn fmt_num(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".into();
    }
    let mag = v.abs().log10().floor();
    if !(-6.0..15.0).contains(&mag) {
        return format!("{v:.3e}");
    }
    let d = (2.0 - mag).clamp(0.0, 9.0) as usize;
    format!("{v:.d$}")
}

pub(super) fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}
