//! Small PNG line plots (plotters, bitmap backend): several series per panel, axis labels,
//! titles, and figures of panels stacked vertically (e.g. damping and frequency vs U).
//!
//! Text is drawn with DejaVu Sans embedded in the binary (`assets/DejaVuSans.ttf`, Bitstream
//! Vera / DejaVu licence in `assets/DejaVuSans-LICENSE.txt`), so plots work on machines without
//! system fonts. The font is registered with plotters' font table under the family name
//! `"sans-serif"` on first use; the table belongs to plotters, registration is idempotent, and
//! this module keeps no state of its own.

use plotters::prelude::*;
use std::path::Path;

/// Smallest and largest figure side, px (the bitmap is allocated before drawing: 3 bytes per
/// pixel, at most 300 MB).
pub const MIN_SIDE: u32 = 100;
/// See [`MIN_SIDE`].
pub const MAX_SIDE: u32 = 10_000;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

/// Plot errors, with the file and the backend's message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlotError {
    /// Drawing or encoding the PNG failed.
    #[error("plot {path}: {reason}")]
    Draw { path: String, reason: String },
    /// Nothing finite to draw.
    #[error("plot {path}: panel {panel:?} has no finite points")]
    Empty { path: String, panel: String },
    /// Values too large to lay out an axis (the padded range overflows).
    #[error("plot {path}: panel {panel:?} has values too large to draw (beyond ±1e300)")]
    Range { path: String, panel: String },
    /// Figure too small or too large.
    #[error(
        "plot {path}: figure size {width} × {height} px, expected {MIN_SIDE} to {MAX_SIDE} px each way"
    )]
    Size {
        path: String,
        width: u32,
        height: u32,
    },
}

/// One line: name (legend) and (x, y) points; non-finite points are skipped.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Points in drawing order.
    pub points: Vec<(f64, f64)>,
}

/// One panel (axes) of a figure.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    /// Panel title.
    pub title: String,
    /// x-axis label (include the unit).
    pub x_label: String,
    /// y-axis label (include the unit).
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Draw a thin horizontal line at y = 0 (e.g. the stability boundary).
    pub zero_line: bool,
    /// Where the legend goes (default upper left).
    pub legend: Legend,
}

/// Legend placement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Legend {
    /// No legend.
    Hidden,
    /// Upper left corner (default).
    #[default]
    UpperLeft,
    /// Upper right corner.
    UpperRight,
    /// Lower left corner.
    LowerLeft,
    /// Lower right corner.
    LowerRight,
}

fn ensure_font() {
    // Idempotent: re-registering the same family/style replaces an identical entry.
    let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT);
}

const COLORS: [RGBColor; 12] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(0, 0, 0),
    RGBColor(128, 0, 64),
];

/// Padded axis range of the values; `None` without values, `Some(Err(()))` when the values are
/// too large to lay out.
fn range(v: impl Iterator<Item = f64>) -> Option<Result<(f64, f64), ()>> {
    let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    if lo.abs().max(hi.abs()) > 1e300 {
        return Some(Err(()));
    }
    // a span lost in round-off of the values themselves counts as a single value
    let pad = if hi - lo > 1e-12 * lo.abs().max(hi.abs()) {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    Some(Ok((lo - pad, hi + pad)))
}

/// Draw `panels` stacked vertically into a PNG of `size` (width, height) px, with an optional
/// overall `title` above them.
pub fn figure(
    path: &Path,
    title: Option<&str>,
    panels: &[Panel],
    size: (u32, u32),
) -> Result<(), PlotError> {
    let name = path.display().to_string();
    if !(MIN_SIDE..=MAX_SIDE).contains(&size.0) || !(MIN_SIDE..=MAX_SIDE).contains(&size.1) {
        return Err(PlotError::Size {
            path: name,
            width: size.0,
            height: size.1,
        });
    }
    ensure_font();
    let err = |e: String| PlotError::Draw {
        path: name.clone(),
        reason: e,
    };
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let root = match title {
        Some(t) => root
            .titled(t, (FAMILY, 22))
            .map_err(|e| err(e.to_string()))?,
        None => root,
    };
    let areas = root.split_evenly((panels.len().max(1), 1));
    for (panel, area) in panels.iter().zip(areas.iter()) {
        let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
        let pts = || {
            panel
                .series
                .iter()
                .flat_map(|s| s.points.iter().filter(finite))
        };
        let (Some(xr), Some(yr)) = (
            range(pts().map(|p| p.0)),
            range(pts().map(|p| p.1).chain(panel.zero_line.then_some(0.0))),
        ) else {
            return Err(PlotError::Empty {
                path: name.clone(),
                panel: panel.title.clone(),
            });
        };
        let (Ok(xr), Ok(yr)) = (xr, yr) else {
            return Err(PlotError::Range {
                path: name.clone(),
                panel: panel.title.clone(),
            });
        };
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, (FAMILY, 18))
            .margin(12)
            .x_label_area_size(42)
            .y_label_area_size(64)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc(panel.x_label.as_str())
            .y_desc(panel.y_label.as_str())
            .label_style((FAMILY, 13))
            .axis_desc_style((FAMILY, 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| err(e.to_string()))?;
        if panel.zero_line {
            chart
                .draw_series(LineSeries::new(
                    [(xr.0, 0.0), (xr.1, 0.0)],
                    BLACK.stroke_width(1),
                ))
                .map_err(|e| err(e.to_string()))?;
        }
        let mut any_label = false;
        for (k, s) in panel.series.iter().enumerate() {
            let color = COLORS[k % COLORS.len()];
            let drawn = chart
                .draw_series(LineSeries::new(
                    s.points.iter().filter(finite).copied(),
                    color.stroke_width(2),
                ))
                .map_err(|e| err(e.to_string()))?;
            if !s.name.is_empty() {
                any_label = true;
                drawn.label(s.name.as_str()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            }
        }
        let position = match panel.legend {
            Legend::Hidden => None,
            Legend::UpperLeft => Some(SeriesLabelPosition::UpperLeft),
            Legend::UpperRight => Some(SeriesLabelPosition::UpperRight),
            Legend::LowerLeft => Some(SeriesLabelPosition::LowerLeft),
            Legend::LowerRight => Some(SeriesLabelPosition::LowerRight),
        };
        if let (true, Some(position)) = (any_label, position) {
            chart
                .configure_series_labels()
                .label_font((FAMILY, 13))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(position)
                .draw()
                .map_err(|e| err(e.to_string()))?;
        }
    }
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

/// A single-panel PNG.
pub fn line_plot(path: &Path, panel: &Panel, size: (u32, u32)) -> Result<(), PlotError> {
    figure(path, None, std::slice::from_ref(panel), size)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_png_and_rejects_bad_input() {
        let dir = std::env::temp_dir().join(format!("piezoflag-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("two_panel.png");
        let sine = |f: f64| Series {
            name: format!("sin({f} x)"),
            points: (0..200)
                .map(|i| {
                    let x = i as f64 * 0.05;
                    (x, (f * x).sin())
                })
                .collect(),
        };
        let panels = [
            Panel {
                title: "Damping".into(),
                x_label: "U (m/s)".into(),
                y_label: "Re s (1/s)".into(),
                series: vec![sine(1.0), sine(2.0)],
                zero_line: true,
                legend: Legend::LowerLeft,
            },
            Panel {
                title: "Frequency".into(),
                x_label: "U (m/s)".into(),
                y_label: "f (Hz)".into(),
                series: vec![sine(0.5)],
                zero_line: false,
                legend: Legend::Hidden,
            },
        ];
        figure(&path, Some("test figure"), &panels, (800, 700)).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        assert!(bytes.len() > 5000, "PNG only {} bytes", bytes.len());
        let empty = Panel {
            series: vec![Series {
                name: "nan".into(),
                points: vec![(f64::NAN, 1.0)],
            }],
            ..Panel::default()
        };
        assert!(matches!(
            line_plot(&dir.join("e.png"), &empty, (400, 300)),
            Err(PlotError::Empty { .. })
        ));
        assert!(matches!(
            line_plot(&dir.join("s.png"), &panels[0], (10, 300)),
            Err(PlotError::Size { .. })
        ));
        assert!(matches!(
            line_plot(&dir.join("s.png"), &panels[0], (400, MAX_SIDE + 1)),
            Err(PlotError::Size { .. })
        ));
        let huge = Panel {
            series: vec![Series {
                name: "huge".into(),
                points: vec![(0.0, -1.7e308), (1.0, 1.7e308)],
            }],
            ..Panel::default()
        };
        assert!(matches!(
            line_plot(&dir.join("h.png"), &huge, (400, 300)),
            Err(PlotError::Range { .. })
        ));
        // a span lost in round-off is drawn as one value, not an empty axis
        let flat = Panel {
            series: vec![Series {
                name: "flat".into(),
                points: vec![(0.0, 1e20), (1.0, 1e20 * (1.0 + f64::EPSILON))],
            }],
            ..Panel::default()
        };
        line_plot(&dir.join("f.png"), &flat, (400, 300)).unwrap();
        std::fs::remove_dir_all(&dir).ok();
    }
}
