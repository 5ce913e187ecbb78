//! A path figure: time panels on the left and a square top view (y against x, equal scales) on
//! the right, e.g. the gripper's world coordinates over a run and its track seen from above.

use std::path::Path;

use plotters::prelude::*;

use crate::{Panel, PlotError, draw_error, ensure_font, finite_range};

/// The ranges of a top view: both axes get the larger span, centred on the data, so a millimetre
/// is as long on x as on y. `None` when there is no finite point.
pub fn equal_ranges(points: &[(f64, f64)]) -> Option<((f64, f64), (f64, f64))> {
    let (x0, x1) = finite_range(points.iter().map(|p| p.0))?;
    let (y0, y1) = finite_range(points.iter().map(|p| p.1))?;
    let half = (x1 - x0).max(y1 - y0) / 2.0;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    Some(((cx - half, cx + half), (cy - half, cy + half)))
}

/// Writes `panels` (sharing the x axis `x_label`) stacked on the left and `top` drawn as a top
/// view on the right: its series' points are (x, y) pairs, both axes in the same unit and scale,
/// and each series' first point is marked with a circle (where it starts).
pub fn panels_with_top_view(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[Panel],
    top: &Panel,
) -> Result<(), PlotError> {
    ensure_font()?;
    let no_data = || PlotError::NoData {
        title: title.to_string(),
    };
    let xs = panels
        .iter()
        .flat_map(|p| p.series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
    let (t0, t1) = finite_range(xs).ok_or_else(no_data)?;
    let all_top: Vec<(f64, f64)> = top
        .series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .collect();
    let ((x0, x1), (y0, y1)) = equal_ranges(&all_top).ok_or_else(no_data)?;
    let rows = panels.len().max(1) as u32;
    let height = (40 + 240 * rows).max(640);
    let root = BitMapBackend::new(path, (800 + height - 40, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_error(path, e))?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| draw_error(path, e))?;
    let (left, right) = root.split_horizontally(800);
    for (panel, area) in panels
        .iter()
        .zip(left.split_evenly((panels.len().max(1), 1)))
    {
        crate::draw_panel(title, &area, panel, (t0, t1), x_label, path, false)?;
    }
    let mut chart = ChartBuilder::on(&right)
        .caption(&top.title, ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(32)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| draw_error(path, e))?;
    chart
        .configure_mesh()
        .x_desc(x_label_of_top(top))
        .y_desc(&top.y_label)
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|e| draw_error(path, e))?;
    for (i, series) in top.series.iter().enumerate() {
        let colour = Palette99::pick(i).to_rgba();
        let points: Vec<(f64, f64)> = series
            .points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        if let Some(&first) = points.first() {
            chart
                .draw_series([Circle::new(first, 6, colour.filled())])
                .map_err(|e| draw_error(path, e))?;
        }
        chart
            .draw_series(LineSeries::new(points, colour.stroke_width(2)))
            .map_err(|e| draw_error(path, e))?
            .label(series.name.clone())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()
        .map_err(|e| draw_error(path, e))?;
    root.present().map_err(|e| draw_error(path, e))
}

/// The top view's x label: the y label's unit with "x" (the panel carries only one label).
fn x_label_of_top(top: &Panel) -> String {
    match top.y_label.find('(') {
        Some(i) => format!("x {}", &top.y_label[i..]),
        None => "x".to_owned(),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::Series;

    #[test]
    fn equal_ranges_take_the_larger_span_on_both_axes() {
        let ((x0, x1), (y0, y1)) = equal_ranges(&[(0.0, 0.0), (100.0, 10.0)]).unwrap();
        assert!(((x1 - x0) - (y1 - y0)).abs() < 1e-9);
        assert!(x1 - x0 >= 100.0);
        assert!((y0 + y1) / 2.0 - 5.0 < 1e-9);
        assert!(equal_ranges(&[(f64::NAN, 1.0)]).is_none());
    }

    #[test]
    fn a_path_figure_is_a_png_and_empty_data_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("path.png");
        let circle: Vec<(f64, f64)> = (0..100)
            .map(|i| {
                let a = f64::from(i) * 0.1;
                (150.0 * a.cos(), 100.0 * a.sin())
            })
            .collect();
        let panel = |name: &str, k: usize| Panel {
            title: name.into(),
            y_label: format!("{name} (mm)"),
            series: vec![Series {
                name: name.into(),
                points: circle
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (i as f64 * 0.01, if k == 0 { p.0 } else { p.1 }))
                    .collect(),
            }],
        };
        let top = Panel {
            title: "top view".into(),
            y_label: "y (mm)".into(),
            series: vec![Series {
                name: "cup".into(),
                points: circle.clone(),
            }],
        };
        panels_with_top_view(&path, "cup", "t (s)", &[panel("x", 0), panel("y", 1)], &top).unwrap();
        assert_eq!(&std::fs::read(&path).unwrap()[1..4], b"PNG");
        let empty = Panel {
            series: vec![],
            ..top.clone()
        };
        let err = panels_with_top_view(&path, "cup", "t", &[panel("x", 0)], &empty).unwrap_err();
        assert!(matches!(err, PlotError::NoData { .. }));
        assert_eq!(x_label_of_top(&top), "x (mm)");
    }
}
