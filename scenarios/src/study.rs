//! What accuracy costs in time: run a scene over a list of resolutions (and optionally over
//! the cartesian product of variants of several keys, e.g. `shape_function=linear,gimp` ×
//! `advection_order=1,2`), collect an error metric, the wall time and the peak memory of each
//! run, fit the order of accuracy, and write a table (Markdown and CSV) and an SVG plot of
//! error against wall-clock time and against resolution.
//!
//! Order: least-squares slope p of log E = log C − p log h over the runs (h ∝ 1/resolution),
//! plus the slope between each pair of successive resolutions.
//!
//! A study loses no finished run: the caller gets every point as soon as it is measured (the
//! CLI rewrites the tables and the plot atomically after each run), and a run that fails or
//! is stopped by SIGINT/SIGTERM ends the study after the runs already done, which stay
//! written.

use crate::memory::{peak_memory, reset_peak_memory};
use crate::plot;
use crate::runner::{self, RunOptions};
use mpmice_engine::io::write_atomic;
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
    /// Peak resident memory of the run (MiB), where the OS reports it.
    pub peak_memory_mb: Option<f64>,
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
    /// metric the scene does not report or that is not a number (exit code 2).
    Input(String),
    /// A run of the study failed (exit code 1).
    Failed(String),
    /// A run was stopped by this signal (SIGINT, SIGTERM): exit code 128 + signal.
    Interrupted(i32, String),
}

impl StudyError {
    /// The process exit code.
    pub fn exit_code(&self) -> i32 {
        match self {
            StudyError::Input(_) => 2,
            StudyError::Failed(_) => 1,
            StudyError::Interrupted(signal, _) => 128 + signal,
        }
    }
}

impl std::fmt::Display for StudyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StudyError::Input(m) | StudyError::Failed(m) | StudyError::Interrupted(_, m) => {
                f.write_str(m)
            }
        }
    }
}

/// The variants of a study: the cartesian product of every `--vary key=v1,v2,...`, in the
/// order given (the last key varies fastest). Each is a label and its `--set` overrides.
pub fn variant_product(varies: &[String]) -> Result<Vec<(String, Vec<String>)>, StudyError> {
    let mut product: Vec<(String, Vec<String>)> = vec![(String::new(), Vec::new())];
    for v in varies {
        let (key, values) = v
            .split_once('=')
            .filter(|(k, vals)| !k.is_empty() && !vals.is_empty())
            .ok_or_else(|| StudyError::Input(format!("--vary `{v}`: expected KEY=V1,V2,...")))?;
        let mut next = Vec::new();
        for (label, sets) in &product {
            for val in values.split(',') {
                let set = format!("{key}={val}");
                let label = if label.is_empty() {
                    set.clone()
                } else {
                    format!("{label} {set}")
                };
                let mut sets = sets.clone();
                sets.push(set);
                next.push((label, sets));
            }
        }
        product = next;
    }
    Ok(product)
}

/// Run the study: every variant of [`variant_product`] at every resolution, with progress on
/// stderr (run k of N, the run's result, overall elapsed time). `on_point` sees the points
/// measured so far after each run; a failed or interrupted run ends the study with the
/// error (the points before it have been seen).
pub fn run_study(
    scene: &Scene,
    sets: &[String],
    resolutions: &[usize],
    metric: &str,
    varies: &[String],
    threads: usize,
    on_point: &mut dyn FnMut(&[StudyPoint]),
) -> Result<Vec<StudyPoint>, StudyError> {
    let variant_sets = variant_product(varies)?;
    let total = variant_sets.len() * resolutions.len();
    // a bad value in any run is bad input before the first run starts, not after hours
    for (label, vset) in &variant_sets {
        for &res in resolutions {
            let all = run_overrides(sets, vset, res);
            let checked = scene.with_overrides(&all).and_then(|s| s.validate());
            checked.map_err(|e| {
                StudyError::Input(format!("{label} resolution {res}: invalid scene:\n{e}"))
            })?;
        }
    }
    let started = std::time::Instant::now();
    let mut points = Vec::new();
    for (label, vset) in &variant_sets {
        for &res in resolutions {
            let opts = RunOptions {
                threads,
                overrides: run_overrides(sets, vset, res),
                ..Default::default()
            };
            let k = points.len() + 1;
            let name = if label.is_empty() { "" } else { label.as_str() };
            if let Some(signal) = crate::signals::received() {
                return Err(StudyError::Interrupted(
                    signal,
                    format!(
                        "interrupted by {} before run {k} of {total}",
                        crate::signals::name(signal)
                    ),
                ));
            }
            eprintln!("[{k}/{total}] {name} resolution {res}: running");
            let own_peak = reset_peak_memory();
            let s = runner::run(scene, &opts).map_err(|e| {
                let message = format!("{label} resolution {res}: {e}");
                match e.exit_code() {
                    2 => StudyError::Input(message),
                    _ => StudyError::Failed(message),
                }
            })?;
            if s.interrupted() {
                let signal = crate::signals::received().unwrap_or(2);
                return Err(StudyError::Interrupted(
                    signal,
                    format!(
                        "{label} resolution {res}: interrupted by {} after step {}",
                        crate::signals::name(signal),
                        s.steps
                    ),
                ));
            }
            if !s.ok() {
                return Err(StudyError::Failed(format!(
                    "{label} resolution {res}: {}",
                    s.status
                )));
            }
            let error = metric_value(&s, metric)?;
            let peak_memory_mb = peak_memory().map(|b| b as f64 / (1024.0 * 1024.0));
            eprintln!(
                "[{k}/{total}] {name} resolution {res}: {metric} = {error:.4e}, {:.3} s, peak {}{}; {:.1} s elapsed",
                s.wall_seconds,
                peak_memory_mb.map_or("?".into(), |m| format!("{m:.0} MiB")),
                if own_peak { "" } else { " (process)" },
                started.elapsed().as_secs_f64()
            );
            points.push(StudyPoint {
                variant: label.clone(),
                resolution: res,
                cells: s.cells,
                particles: s.particles,
                steps: s.steps,
                wall_seconds: s.wall_seconds,
                peak_memory_mb,
                error,
            });
            on_point(&points);
        }
    }
    Ok(points)
}

/// The overrides of one run: the study's, the variant's, the resolution.
fn run_overrides(sets: &[String], variant: &[String], resolution: usize) -> Vec<String> {
    let mut all = sets.to_vec();
    all.extend(variant.iter().cloned());
    all.push(format!("resolution={resolution}"));
    all
}

/// The study's metric from a run's summary: a number, or an error that says whether the
/// metric is missing or not numeric.
fn metric_value(s: &runner::Summary, metric: &str) -> Result<f64, StudyError> {
    let numeric: Vec<&String> = s
        .metrics
        .iter()
        .filter(|(_, v)| v.is_f64() || v.is_i64() || v.is_u64())
        .map(|(k, _)| k)
        .collect();
    match s.metrics.get(metric) {
        Some(v) => v.as_f64().ok_or_else(|| {
            StudyError::Input(format!(
                "--metric: metric `{metric}` of scene `{}` is not numeric (it is {v}); numeric metrics: {numeric:?}",
                s.scenario
            ))
        }),
        None => Err(StudyError::Input(format!(
            "--metric: scene `{}` has no metric `{metric}`; numeric metrics: {numeric:?}",
            s.scenario
        ))),
    }
}

/// Markdown table with orders per variant.
pub fn markdown(points: &[StudyPoint], metric: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| variant | resolution | cells | particles | steps | wall (s) | peak memory (MiB) | {metric} | order vs previous |"
    );
    s.push_str("|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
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
                "| {} | {} | {} | {} | {} | {:.3} | {} | {:.4e} | {o} |",
                if v.is_empty() { "-" } else { &v },
                p.resolution,
                p.cells,
                p.particles,
                p.steps,
                p.wall_seconds,
                p.peak_memory_mb.map_or("—".into(), |m| format!("{m:.0}")),
                p.error
            );
        }
        let _ = writeln!(
            s,
            "| {} | least-squares order | | | | | | | **{order:.2}** |",
            if v.is_empty() { "-" } else { &v }
        );
    }
    s
}

/// CSV of the points.
pub fn csv(points: &[StudyPoint]) -> String {
    let mut s = String::from(
        "variant,resolution,cells,particles,steps,wall_seconds,peak_memory_mb,error\n",
    );
    for p in points {
        let mem = p
            .peak_memory_mb
            .map_or(String::new(), |m| format!("{m:.1}"));
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{mem},{}",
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

/// SVG with two log–log panels: error against wall time and against resolution, one series
/// per variant, each labelled with its least-squares order.
pub fn svg(points: &[StudyPoint], title: &str, metric: &str) -> String {
    let series = |x: fn(&StudyPoint) -> f64| -> Vec<plot::Series> {
        variants(points)
            .iter()
            .enumerate()
            .map(|(c, v)| {
                let pts: Vec<&StudyPoint> = points.iter().filter(|p| &p.variant == v).collect();
                let (order, _) = fit_order(
                    &pts.iter()
                        .map(|p| (p.resolution as f64, p.error))
                        .collect::<Vec<_>>(),
                );
                let name = if v.is_empty() { "runs" } else { v.as_str() };
                plot::Series {
                    label: format!("{name} (order {order:.2})"),
                    points: pts.iter().map(|p| (x(p), p.error)).collect(),
                    mark: plot::Mark::LineCircles,
                    color: c,
                }
            })
            .collect()
    };
    let panels = [
        plot::Panel {
            x_label: "wall-clock time (s)".into(),
            y_label: metric.into(),
            series: series(|p| p.wall_seconds),
        },
        plot::Panel {
            x_label: "resolution (cells per reference length)".into(),
            y_label: metric.into(),
            series: series(|p| p.resolution as f64),
        },
    ];
    plot::loglog_panels(title, &panels, (1000, 440)).unwrap_or_else(|e| {
        format!("<svg xmlns=\"http://www.w3.org/2000/svg\"><text x=\"10\" y=\"20\">plot failed: {e}</text></svg>\n")
    })
}

/// Write `study.md`, `study.csv`, `study.svg` into `dir`, each atomically (a study stopped
/// while writing keeps the previous complete files).
pub fn write(dir: &Path, points: &[StudyPoint], title: &str, metric: &str) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    write_atomic(&dir.join("study.md"), markdown(points, metric))?;
    write_atomic(&dir.join("study.csv"), csv(points))?;
    write_atomic(&dir.join("study.svg"), svg(points, title, metric))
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

    #[test]
    fn variants_are_the_cartesian_product_of_every_vary() {
        let v = variant_product(&[
            "shape_function=linear,gimp".into(),
            "advection_order=1,2,3".into(),
        ])
        .unwrap();
        assert_eq!(v.len(), 6);
        assert_eq!(v[0].0, "shape_function=linear advection_order=1");
        assert_eq!(v[5].0, "shape_function=gimp advection_order=3");
        assert_eq!(
            v[4].1,
            vec![
                "shape_function=gimp".to_string(),
                "advection_order=2".into()
            ]
        );
        assert_eq!(variant_product(&[]).unwrap().len(), 1);
        assert!(variant_product(&["shape_function".into()]).is_err());
    }
}
