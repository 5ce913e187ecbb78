//! PNG charts of what the arm did: stacked time-series panels (joint angles, gripper world
//! coordinates, as the seed's Figs. 4 to 6), a path figure (time panels beside a top view with
//! equal scales, [`panels_with_top_view`]) and histograms (the servo loop's jitter).
//!
//! Text is drawn with a TrueType font loaded from the system (Debian `fonts-dejavu-core`, which
//! `scripts/test` and `scripts/demo` install), so no font stack or X server is involved.
#![warn(missing_docs)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;

mod xy;
pub use xy::{equal_ranges, panels_with_top_view};

/// Where the font is looked for, first found wins.
pub const FONT_PATHS: [&str; 2] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// Why a chart could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// No font file was found.
    #[error("no font to label the chart with: looked for {tried:?} (install fonts-dejavu-core)")]
    NoFont {
        /// The paths tried.
        tried: Vec<PathBuf>,
    },
    /// A series has no finite point, so no axis range can be made.
    #[error("chart '{title}': no finite data to plot")]
    NoData {
        /// The chart's title.
        title: String,
    },
    /// Drawing or encoding failed.
    #[error("chart {path}: {message}")]
    Draw {
        /// The output file.
        path: PathBuf,
        /// What the drawing backend said.
        message: String,
    },
}

/// One named line of points.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// The points (x, y).
    pub points: Vec<(f64, f64)>,
}

/// One panel of a stacked chart: a y axis and its lines.
#[derive(Debug, Clone)]
pub struct Panel {
    /// The panel's caption.
    pub title: String,
    /// The y axis label, with its unit.
    pub y_label: String,
    /// The lines drawn in it.
    pub series: Vec<Series>,
}

/// One bar of a histogram: `[lo, hi)` and how many samples fell in it.
#[derive(Debug, Clone, Copy)]
pub struct Bin {
    /// Lower edge.
    pub lo: f64,
    /// Upper edge.
    pub hi: f64,
    /// Samples in the bin.
    pub count: u64,
}

fn ensure_font() -> Result<(), PlotError> {
    static FONT: OnceLock<bool> = OnceLock::new();
    let ok = *FONT.get_or_init(|| {
        FONT_PATHS
            .iter()
            .find_map(|p| std::fs::read(p).ok())
            .is_some_and(|bytes| {
                // The registry keeps a &'static reference: the font lives as long as the process.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok()
            })
    });
    if ok {
        Ok(())
    } else {
        Err(PlotError::NoFont {
            tried: FONT_PATHS.iter().map(PathBuf::from).collect(),
        })
    }
}

fn draw_error(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn finite_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return None;
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    Some((lo - pad, hi + pad))
}

/// One panel of time series on `area` over `x_range`, each series in its palette colour (with a
/// legend of the series' names when `legend`); `title` names the plot if the panel has no data.
pub(crate) fn draw_panel(
    title: &str,
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    panel: &Panel,
    (x0, x1): (f64, f64),
    x_label: &str,
    path: &Path,
    legend: bool,
) -> Result<(), PlotError> {
    let ys = panel
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1));
    let (y0, y1) = finite_range(ys).ok_or_else(|| PlotError::NoData {
        title: title.to_string(),
    })?;
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| draw_error(path, e))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(&panel.y_label)
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|e| draw_error(path, e))?;
    for (i, series) in panel.series.iter().enumerate() {
        let colour = Palette99::pick(i).to_rgba();
        let points = series
            .points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite());
        let drawn = chart
            .draw_series(LineSeries::new(points, colour.stroke_width(2)))
            .map_err(|e| draw_error(path, e))?;
        if legend {
            drawn.label(series.name.clone()).legend(move |(x, y)| {
                PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2))
            });
        }
    }
    if legend {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .draw()
            .map_err(|e| draw_error(path, e))?;
    }
    Ok(())
}

/// Stacked panels sharing one x axis, written as a PNG of `width` pixels wide.
pub fn panels(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[Panel],
    width: u32,
) -> Result<(), PlotError> {
    ensure_font()?;
    let no_data = || PlotError::NoData {
        title: title.to_string(),
    };
    let xs = panels
        .iter()
        .flat_map(|p| p.series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
    let (x0, x1) = finite_range(xs).ok_or_else(no_data)?;
    let height = 40 + 260 * panels.len().max(1) as u32;
    let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_error(path, e))?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| draw_error(path, e))?;
    let areas = root.split_evenly((panels.len().max(1), 1));
    for (panel, area) in panels.iter().zip(areas) {
        draw_panel(title, &area, panel, (x0, x1), x_label, path, true)?;
    }
    root.present().map_err(|e| draw_error(path, e))
}

/// A histogram with a logarithmic count axis (so the rare tail of a latency figure shows).
pub fn histogram(path: &Path, title: &str, x_label: &str, bins: &[Bin]) -> Result<(), PlotError> {
    ensure_font()?;
    let no_data = || PlotError::NoData {
        title: title.to_string(),
    };
    let (x0, x1) = finite_range(bins.iter().flat_map(|b| [b.lo, b.hi])).ok_or_else(no_data)?;
    let top = bins.iter().map(|b| b.count).max().unwrap_or(1).max(1) as f64 * 2.0;
    let root = BitMapBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_error(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, (0.5f64..top).log_scale())
        .map_err(|e| draw_error(path, e))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc("count")
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|e| draw_error(path, e))?;
    let bars = bins.iter().filter(|b| b.count > 0).map(|b| {
        Rectangle::new(
            [(b.lo, 0.5), (b.hi, b.count as f64)],
            BLUE.mix(0.6).filled(),
        )
    });
    chart.draw_series(bars).map_err(|e| draw_error(path, e))?;
    root.present().map_err(|e| draw_error(path, e))
}

/// One panel of [`log_histograms`]: a caption and its bars.
#[derive(Debug, Clone)]
pub struct HistogramPanel {
    /// The panel's caption (say what is counted, and its key figures).
    pub title: String,
    /// The bars; edges must be above 0 (the x axis is logarithmic).
    pub bins: Vec<Bin>,
}

/// Stacked histograms with logarithmic x *and* count axes, one panel per figure, each with its own
/// x range. Geometric bins (a constant ratio between edges) then draw as equal widths, so a
/// latency figure's bulk and its rare tail are both visible.
pub fn log_histograms(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[HistogramPanel],
) -> Result<(), PlotError> {
    ensure_font()?;
    let no_data = || PlotError::NoData {
        title: title.to_string(),
    };
    if panels.is_empty() {
        return Err(no_data());
    }
    let height = 40 + 300 * panels.len() as u32;
    let root = BitMapBackend::new(path, (900, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_error(path, e))?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| draw_error(path, e))?;
    for (panel, area) in panels.iter().zip(root.split_evenly((panels.len(), 1))) {
        let edges = panel
            .bins
            .iter()
            .flat_map(|b| [b.lo, b.hi])
            .filter(|v| v.is_finite() && *v > 0.0);
        let (lo, hi) = edges.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
        if lo >= hi {
            return Err(no_data());
        }
        let top = panel.bins.iter().map(|b| b.count).max().unwrap_or(1).max(1) as f64 * 2.0;
        let mut chart = ChartBuilder::on(&area)
            .caption(&panel.title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(64)
            .build_cartesian_2d((lo..hi).log_scale(), (0.5f64..top).log_scale())
            .map_err(|e| draw_error(path, e))?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc("count")
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(|e| draw_error(path, e))?;
        let bars = panel
            .bins
            .iter()
            .filter(|b| b.count > 0 && b.lo > 0.0 && b.hi > b.lo)
            .map(|b| {
                Rectangle::new(
                    [(b.lo, 0.5), (b.hi, b.count as f64)],
                    BLUE.mix(0.6).filled(),
                )
            });
        chart.draw_series(bars).map_err(|e| draw_error(path, e))?;
    }
    root.present().map_err(|e| draw_error(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panels_write_a_png() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.png");
        let line = |k: f64| Series {
            name: format!("k={k}"),
            points: (0..50).map(|i| (i as f64, k * i as f64)).collect(),
        };
        let panel = Panel {
            title: "lines".into(),
            y_label: "y (mm)".into(),
            series: vec![line(1.0), line(2.0)],
        };
        panels(&path, "test", "t (s)", &[panel.clone(), panel], 800).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
    }

    #[test]
    fn empty_data_is_an_error_not_a_panic() {
        let dir = tempfile::tempdir().unwrap();
        let panel = Panel {
            title: "none".into(),
            y_label: "y".into(),
            series: vec![],
        };
        let err = panels(&dir.path().join("e.png"), "empty", "t", &[panel], 400).unwrap_err();
        assert!(matches!(err, PlotError::NoData { .. }));
    }

    #[test]
    fn log_histograms_write_one_png_with_a_panel_each() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("l.png");
        let geometric = |scale: f64| HistogramPanel {
            title: format!("scale {scale}"),
            bins: (0..30)
                .map(|i| Bin {
                    lo: scale * 1.25f64.powi(i),
                    hi: scale * 1.25f64.powi(i + 1),
                    count: if i % 7 == 3 { 0 } else { 1 << (30 - i) },
                })
                .collect(),
        };
        let panels = [geometric(1.0), geometric(500.0)];
        log_histograms(&path, "latency", "round trip (us)", &panels).unwrap();
        assert!(std::fs::metadata(&path).unwrap().len() > 1000);
        let err = log_histograms(&path, "none", "x", &[]).unwrap_err();
        assert!(matches!(err, PlotError::NoData { .. }));
        let zero = HistogramPanel {
            title: "zero".into(),
            bins: vec![Bin {
                lo: 0.0,
                hi: 0.0,
                count: 3,
            }],
        };
        let err = log_histograms(&path, "zero", "x", &[zero]).unwrap_err();
        assert!(matches!(err, PlotError::NoData { .. }));
    }

    #[test]
    fn histogram_writes_a_png() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("h.png");
        let bins: Vec<Bin> = (0..20)
            .map(|i| Bin {
                lo: i as f64,
                hi: i as f64 + 1.0,
                count: 1 << (20 - i),
            })
            .collect();
        histogram(&path, "jitter", "lateness (us)", &bins).unwrap();
        assert!(std::fs::metadata(&path).unwrap().len() > 1000);
    }
}
