//! Plots of what the runs measured, as SVG (no system libraries, no fonts needed: text goes
//! into the SVG as text), drawn with the `plotters` crate: log–log panels for the accuracy–cost
//! studies (error against wall-clock time and against resolution, one series per variant,
//! each labelled with its fitted order) and linear plots for profiles against an exact
//! solution (the cylinder's σ_r, σ_θ against Lamé, the paper's Fig. 2a).

use plotters::prelude::*;
use std::ops::Range;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mark {
    /// A line through the points (e.g. an exact solution).
    Line,
    /// Open circles at the points.
    Circles,
    /// Open squares at the points.
    Squares,
    /// A line with filled circles at the points.
    LineCircles,
}

/// One labelled series of (x, y) points.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// The points (x, y).
    pub points: Vec<(f64, f64)>,
    /// Drawing style.
    pub mark: Mark,
    /// Palette index (series with the same index share a colour).
    pub color: usize,
}

/// One panel: axis labels and its series.
#[derive(Clone, Debug)]
pub struct Panel {
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// The series.
    pub series: Vec<Series>,
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// A tick label without float noise: integers as integers, small values in e-notation.
fn tick_label(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-2..1e5).contains(&a) {
        let s = format!("{v:.1e}");
        s.replace(".0e", "e")
    } else if (v - v.round()).abs() < 1e-9 * a.max(1.0) {
        format!("{}", v.round())
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// Range of the positive values of `v` on a log axis, padded by a few percent per side.
fn log_range(v: impl Iterator<Item = f64>) -> Range<f64> {
    let (lo, hi) = v
        .filter(|x| *x > 0.0 && x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !lo.is_finite() {
        return 0.1..10.0;
    }
    let pad = ((hi / lo).log10() * 0.08).max(0.05);
    lo / 10f64.powf(pad)..hi * 10f64.powf(pad)
}

/// Range of `v` on a linear axis, padded by 6 % of the span per side.
fn lin_range(v: impl Iterator<Item = f64>) -> Range<f64> {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let span = if hi > lo { hi - lo } else { 1.0 };
    lo - 0.06 * span..hi + 0.06 * span
}

/// Draw one series on a chart (whatever its coordinate kind).
fn draw_series<DB, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    s: &Series,
) -> Result<(), String>
where
    DB: DrawingBackend,
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>,
{
    let c = color(s.color);
    let pts = s.points.clone();
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    match s.mark {
        Mark::Line => {
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                .map_err(err)?
                .label(s.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
        }
        Mark::LineCircles => {
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(err)?
                .label(s.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
            chart
                .draw_series(pts.into_iter().map(|p| Circle::new(p, 4, c.filled())))
                .map_err(err)?;
        }
        Mark::Circles => {
            chart
                .draw_series(
                    pts.into_iter()
                        .map(|p| Circle::new(p, 3, c.stroke_width(1))),
                )
                .map_err(err)?
                .label(s.label.clone())
                .legend(move |(x, y)| Circle::new((x + 10, y), 3, c.stroke_width(1)));
        }
        Mark::Squares => {
            chart
                .draw_series(pts.into_iter().map(|p| {
                    EmptyElement::at(p) + Rectangle::new([(-3, -3), (3, 3)], c.stroke_width(1))
                }))
                .map_err(err)?
                .label(s.label.clone())
                .legend(move |(x, y)| {
                    Rectangle::new([(x + 7, y - 3), (x + 13, y + 3)], c.stroke_width(1))
                });
        }
    }
    Ok(())
}

/// Draw every series of a panel and its legend at `legend`.
fn draw_all<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    series: &[Series],
    legend: SeriesLabelPosition,
) -> Result<(), String>
where
    DB: DrawingBackend + 'a,
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>,
{
    for s in series {
        draw_series(chart, s)?;
    }
    chart
        .configure_series_labels()
        .position(legend)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())
}

/// Side-by-side panels with log–log axes, a common title, ticks, grid and a legend per panel.
pub fn loglog_panels(title: &str, panels: &[Panel], size: (u32, u32)) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let root = root
            .titled(title, ("sans-serif", 18))
            .map_err(|e| e.to_string())?;
        let areas = root.split_evenly((1, panels.len().max(1)));
        for (area, panel) in areas.iter().zip(panels) {
            let all = || panel.series.iter().flat_map(|s| s.points.iter());
            let xr = log_range(all().map(|p| p.0));
            let yr = log_range(all().map(|p| p.1));
            let mut chart = ChartBuilder::on(area)
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(64)
                .build_cartesian_2d(xr.log_scale(), yr.log_scale())
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc(panel.x_label.as_str())
                .y_desc(panel.y_label.as_str())
                .x_label_formatter(&|v| tick_label(*v))
                .y_label_formatter(&|v| tick_label(*v))
                .draw()
                .map_err(|e| e.to_string())?;
            draw_all(&mut chart, &panel.series, SeriesLabelPosition::LowerLeft)?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

/// One panel with linear axes (e.g. a profile against its exact solution).
pub fn linear_plot(title: &str, panel: &Panel, size: (u32, u32)) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let all = || panel.series.iter().flat_map(|s| s.points.iter());
        let xr = lin_range(all().map(|p| p.0));
        let yr = lin_range(all().map(|p| p.1));
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(xr, yr)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(panel.x_label.as_str())
            .y_desc(panel.y_label.as_str())
            .draw()
            .map_err(|e| e.to_string())?;
        draw_all(&mut chart, &panel.series, SeriesLabelPosition::UpperRight)?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn panel(points: Vec<(f64, f64)>) -> Panel {
        Panel {
            x_label: "resolution".into(),
            y_label: "error".into(),
            series: vec![Series {
                label: "gimp (order 0.91)".into(),
                points,
                mark: Mark::LineCircles,
                color: 0,
            }],
        }
    }

    #[test]
    fn a_loglog_plot_has_axes_labels_and_the_legend() {
        let svg = loglog_panels(
            "cylinder",
            &[panel(vec![(24.0, 0.047), (48.0, 0.024), (96.0, 0.013)])],
            (640, 400),
        )
        .unwrap();
        assert!(svg.starts_with("<svg"));
        for text in ["cylinder", "resolution", "error", "gimp (order 0.91)"] {
            assert!(svg.contains(text), "plot lacks `{text}`");
        }
        // Three markers of the series.
        assert_eq!(svg.matches("<circle").count(), 3, "{svg}");
    }

    #[test]
    fn tick_labels_carry_no_float_noise() {
        assert_eq!(tick_label(100.0), "100");
        assert_eq!(tick_label(0.25), "0.25");
        assert_eq!(tick_label(0.001), "1e-3");
        assert_eq!(tick_label(2.5e-4), "2.5e-4");
        assert_eq!(tick_label(-19.4), "-19.4");
    }

    #[test]
    fn a_linear_plot_draws_every_series() {
        let mut p = panel(vec![(0.5, -19.4), (1.0, 0.0)]);
        p.series.push(Series {
            label: "particles".into(),
            points: vec![(0.6, -10.0), (0.7, -6.0)],
            mark: Mark::Squares,
            color: 1,
        });
        let svg = linear_plot("profile", &p, (640, 440)).unwrap();
        assert!(svg.contains("particles") && svg.contains("profile"));
        assert!(
            svg.matches("<rect").count() >= 3,
            "two square markers and the frame"
        );
    }
}
