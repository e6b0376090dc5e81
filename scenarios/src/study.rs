//! What accuracy costs in time: run a scene over a list of resolutions (and optionally over
//! variants of one key, e.g. `shape_function=linear,gimp`), collect an error metric and the
//! wall time of each run, fit the order of accuracy, and write a table (Markdown and CSV) and
//! an SVG plot of error against wall-clock time and against resolution.
//!
//! Order: least-squares slope p of log E = log C − p log h over the runs (h ∝ 1/resolution),
//! plus the slope between each pair of successive resolutions.

use crate::runner::{self, RunOptions};
use mpmice_engine::scene::Scene;
use std::fmt::Write as _;
use std::path::Path;

/// One run of a study.
#[derive(Clone, Debug, serde::Serialize)]
pub struct StudyPoint {
    /// Variant label (e.g. `shape_function=gimp`), empty without variants.
    pub variant: String,
    /// Resolution (cells along the reference length).
    pub resolution: usize,
    /// Interior cells.
    pub cells: usize,
    /// Particles.
    pub particles: usize,
    /// Steps taken.
    pub steps: u64,
    /// Wall time of the run (s).
    pub wall_seconds: f64,
    /// The metric.
    pub error: f64,
}

/// Least-squares order p (error ∝ resolution^−p) and the pairwise orders.
pub fn fit_order(points: &[(f64, f64)]) -> (f64, Vec<f64>) {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(_, e)| *e > 0.0)
        .map(|(r, e)| (r.ln(), e.ln()))
        .collect();
    let n = pts.len() as f64;
    if pts.len() < 2 {
        return (f64::NAN, Vec::new());
    }
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let pairwise = pts
        .windows(2)
        .map(|w| -(w[1].1 - w[0].1) / (w[1].0 - w[0].0))
        .collect();
    (-sxy / sxx, pairwise)
}

/// Why a study stopped.
#[derive(Debug, Clone, PartialEq)]
pub enum StudyError {
    /// Bad input: a `--vary` that is not `key=v1,v2`, a bad override or resolution, a
    /// metric the scene does not report (exit code 2).
    Input(String),
    /// A run of the study failed (exit code 1).
    Failed(String),
}

impl StudyError {
    /// The process exit code.
    pub fn exit_code(&self) -> i32 {
        match self {
            StudyError::Input(_) => 2,
            StudyError::Failed(_) => 1,
        }
    }
}

impl std::fmt::Display for StudyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StudyError::Input(m) | StudyError::Failed(m) => f.write_str(m),
        }
    }
}

/// Run the study. `variants` is `key=v1,v2,...` or empty.
pub fn run_study(
    scene: &Scene,
    sets: &[String],
    resolutions: &[usize],
    metric: &str,
    variants: Option<&str>,
    threads: usize,
) -> Result<Vec<StudyPoint>, StudyError> {
    let variant_sets: Vec<(String, Vec<String>)> = match variants {
        None => vec![(String::new(), Vec::new())],
        Some(v) => {
            let (key, values) = v.split_once('=').ok_or_else(|| {
                StudyError::Input(format!("--vary expects KEY=V1,V2,...; got `{v}`"))
            })?;
            values
                .split(',')
                .map(|val| (format!("{key}={val}"), vec![format!("{key}={val}")]))
                .collect()
        }
    };
    let mut points = Vec::new();
    for (label, vset) in &variant_sets {
        for &res in resolutions {
            let mut all = sets.to_vec();
            all.extend(vset.iter().cloned());
            all.push(format!("resolution={res}"));
            let opts = RunOptions {
                threads,
                overrides: all,
                ..Default::default()
            };
            let s = runner::run(scene, &opts).map_err(|e| {
                let message = format!("{label} resolution {res}: {e}");
                match e.exit_code() {
                    2 => StudyError::Input(message),
                    _ => StudyError::Failed(message),
                }
            })?;
            if !s.ok() {
                return Err(StudyError::Failed(format!(
                    "{label} resolution {res}: {}",
                    s.status
                )));
            }
            let error = s
                .metrics
                .get(metric)
                .and_then(|v| v.as_f64())
                .ok_or_else(|| {
                    StudyError::Input(format!(
                        "--metric: scene `{}` has no metric `{metric}`; metrics: {:?}",
                        s.scenario,
                        s.metrics.keys().collect::<Vec<_>>()
                    ))
                })?;
            eprintln!(
                "{label} resolution {res}: {metric} = {error:.4e}, {:.3} s",
                s.wall_seconds
            );
            points.push(StudyPoint {
                variant: label.clone(),
                resolution: res,
                cells: s.cells,
                particles: s.particles,
                steps: s.steps,
                wall_seconds: s.wall_seconds,
                error,
            });
        }
    }
    Ok(points)
}

/// Markdown table with orders per variant.
pub fn markdown(points: &[StudyPoint], metric: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| variant | resolution | cells | particles | steps | wall (s) | {metric} | order vs previous |"
    );
    s.push_str("|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for v in variants(points) {
        let pts: Vec<&StudyPoint> = points.iter().filter(|p| p.variant == v).collect();
        let (order, pairwise) = fit_order(
            &pts.iter()
                .map(|p| (p.resolution as f64, p.error))
                .collect::<Vec<_>>(),
        );
        for (i, p) in pts.iter().enumerate() {
            let o = if i == 0 {
                String::from("—")
            } else {
                pairwise
                    .get(i - 1)
                    .map_or("—".into(), |o| format!("{o:.2}"))
            };
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {:.3} | {:.4e} | {o} |",
                if v.is_empty() { "-" } else { &v },
                p.resolution,
                p.cells,
                p.particles,
                p.steps,
                p.wall_seconds,
                p.error
            );
        }
        let _ = writeln!(
            s,
            "| {} | least-squares order | | | | | | **{order:.2}** |",
            if v.is_empty() { "-" } else { &v }
        );
    }
    s
}

/// CSV of the points.
pub fn csv(points: &[StudyPoint]) -> String {
    let mut s = String::from("variant,resolution,cells,particles,steps,wall_seconds,error\n");
    for p in points {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{}",
            p.variant, p.resolution, p.cells, p.particles, p.steps, p.wall_seconds, p.error
        );
    }
    s
}

fn variants(points: &[StudyPoint]) -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    for p in points {
        if !v.contains(&p.variant) {
            v.push(p.variant.clone());
        }
    }
    v
}

/// A plot panel: x-axis label and the x value of a point.
type Panel = (&'static str, fn(&StudyPoint) -> f64);

/// SVG with two log–log panels: error vs wall time, error vs resolution.
pub fn svg(points: &[StudyPoint], title: &str, metric: &str) -> String {
    const W: f64 = 900.0;
    const H: f64 = 400.0;
    const COLORS: [&str; 6] = [
        "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf",
    ];
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{W}\" height=\"{H}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"{}\" y=\"20\" text-anchor=\"middle\" font-size=\"15\">{}</text>\n",
        W / 2.0,
        xml(title)
    );
    let panels: [Panel; 2] = [
        ("wall-clock time (s)", |p| p.wall_seconds),
        ("resolution (cells per reference length)", |p| {
            p.resolution as f64
        }),
    ];
    let ys: Vec<f64> = points
        .iter()
        .map(|p| p.error)
        .filter(|e| *e > 0.0)
        .collect();
    if ys.is_empty() {
        s.push_str("</svg>\n");
        return s;
    }
    let (ylo, yhi) = log_range(&ys);
    for (k, (xlabel, fx)) in panels.iter().enumerate() {
        let x0 = 70.0 + k as f64 * (W / 2.0);
        let (pw, ph, y0) = (W / 2.0 - 100.0, H - 110.0, 40.0);
        let xs: Vec<f64> = points.iter().map(fx).filter(|x| *x > 0.0).collect();
        let (xlo, xhi) = log_range(&xs);
        let px = |x: f64| x0 + (x.log10() - xlo) / (xhi - xlo) * pw;
        let py = |y: f64| y0 + ph - (y.log10() - ylo) / (yhi - ylo) * ph;
        let _ = writeln!(
            s,
            "<rect x=\"{x0}\" y=\"{y0}\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"black\"/>"
        );
        for v in log_ticks(xlo, xhi) {
            let (x, yb, yt) = (px(v), y0 + ph, y0 + ph + 15.0);
            let label = tick_label(v);
            let _ = writeln!(
                s,
                "<line x1=\"{x}\" x2=\"{x}\" y1=\"{y0}\" y2=\"{yb}\" stroke=\"#ddd\"/><text x=\"{x}\" y=\"{yt}\" text-anchor=\"middle\">{label}</text>"
            );
        }
        for v in log_ticks(ylo, yhi) {
            let (xr, y, xt, yt) = (x0 + pw, py(v), x0 - 4.0, py(v) + 4.0);
            let label = tick_label(v);
            let _ = writeln!(
                s,
                "<line x1=\"{x0}\" x2=\"{xr}\" y1=\"{y}\" y2=\"{y}\" stroke=\"#ddd\"/><text x=\"{xt}\" y=\"{yt}\" text-anchor=\"end\">{label}</text>"
            );
        }
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
            x0 + pw / 2.0,
            y0 + ph + 35.0,
            xml(xlabel)
        );
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" transform=\"rotate(-90 {} {})\">{}</text>",
            x0 - 50.0,
            y0 + ph / 2.0,
            x0 - 50.0,
            y0 + ph / 2.0,
            xml(metric)
        );
        for (c, v) in variants(points).iter().enumerate() {
            let color = COLORS[c % COLORS.len()];
            let pts: Vec<(f64, f64)> = points
                .iter()
                .filter(|p| &p.variant == v && p.error > 0.0)
                .map(|p| (px(fx(p)), py(p.error)))
                .collect();
            let path: Vec<String> = pts.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
            let _ = writeln!(
                s,
                "<polyline points=\"{}\" fill=\"none\" stroke=\"{color}\" stroke-width=\"2\"/>",
                path.join(" ")
            );
            for (x, y) in &pts {
                let _ = writeln!(
                    s,
                    "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"4\" fill=\"{color}\"/>"
                );
            }
            if k == 0 {
                let label = if v.is_empty() { "runs" } else { v.as_str() };
                let _ = writeln!(
                    s,
                    "<text x=\"{}\" y=\"{}\" fill=\"{color}\">{}</text>",
                    x0 + 10.0,
                    y0 + 18.0 + 16.0 * c as f64,
                    xml(label)
                );
            }
        }
    }
    s.push_str("</svg>\n");
    s
}

/// Ticks at 1, 2 and 5 × 10^k inside [10^lo, 10^hi] (log10 bounds).
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let mut t = Vec::new();
    for e in (lo.floor() as i32)..=(hi.ceil() as i32) {
        for m in [1.0, 2.0, 5.0] {
            let v = m * 10f64.powi(e);
            if v.log10() >= lo && v.log10() <= hi {
                t.push(v);
            }
        }
    }
    t
}

fn tick_label(v: f64) -> String {
    let e = v.log10().floor() as i32;
    let m = (v / 10f64.powi(e)).round();
    if (-2..=3).contains(&e) {
        format!("{}", m * 10f64.powi(e))
    } else {
        format!("{m}e{e}")
    }
}

fn log_range(v: &[f64]) -> (f64, f64) {
    let lo = v.iter().cloned().fold(f64::INFINITY, f64::min).log10();
    let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max).log10();
    let pad = ((hi - lo) * 0.08).max(0.05);
    (lo - pad, hi + pad)
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Write `study.md`, `study.csv`, `study.svg` into `dir` (each atomically); errors name the
/// path.
pub fn write(dir: &Path, points: &[StudyPoint], title: &str, metric: &str) -> std::io::Result<()> {
    use crate::output::at_path;
    at_path(dir, std::fs::create_dir_all(dir))?;
    let files = [
        ("study.md", markdown(points, metric)),
        ("study.csv", csv(points)),
        ("study.svg", svg(points, title, metric)),
    ];
    for (name, text) in files {
        let path = dir.join(name);
        at_path(&path, mpmice_engine::io::write_atomic(&path, text))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_fit_recovers_a_power_law() {
        let pts: Vec<(f64, f64)> = [10.0, 20.0, 40.0, 80.0]
            .iter()
            .map(|r: &f64| (*r, 3.0 * r.powf(-1.7)))
            .collect();
        let (p, pair) = fit_order(&pts);
        assert!((p - 1.7).abs() < 1e-12);
        assert!(pair.iter().all(|q| (q - 1.7).abs() < 1e-12));
    }
}
