//! The one font of every chart: DejaVu Sans, embedded by the `dejavu` crate, so no font is
//! read from the system.

use anyhow::Result;
use plotters::style::FontStyle;
use std::sync::OnceLock;

/// The family name the embedded font is registered under.
pub const FONT: &str = "sans-serif";

/// Registers the embedded DejaVu Sans under `FONT`, once per process.
pub fn register_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
    });
    anyhow::ensure!(
        ok,
        "registering the embedded DejaVu Sans font: not a valid font"
    );
    Ok(())
}
