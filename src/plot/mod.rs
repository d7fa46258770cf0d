//! `v2x plot DIR`: figures of a sweep's `results.csv` (also drawn at the end
//! of `v2x sweep`), as PNG and SVG, plus `summary.csv` with the numbers.
//!
//! - Line plots: the mean of a metric over the seeds against one parameter,
//!   with a band of the 95 % confidence interval of the mean
//!   (`t(0.975, n-1) * s / sqrt(n)`), one line per profile, one panel per
//!   combination of the other varied parameters.
//!   `line-<metric>-vs-<x>.{png,svg}`.
//! - Heatmaps: the mean of a metric over two parameters, one panel per
//!   profile (and combination of the rest), the value written in each cell.
//!   `heat-<metric>-<x>-<y>.{png,svg}`.
//!
//! Means are over the runs where the metric has a value: a run that never
//! activated has no activation distance, so plot `activated` as well where
//! that matters.

mod data;
mod heat;
mod line;
mod stats;
mod style;
mod summary;

use crate::results::{self, SUMMARY_CSV};
use anyhow::Context;
use data::Data;
use std::path::{Path, PathBuf};

pub use crate::results::PlotSpec;
pub use stats::{mean_ci95, t_crit_95};

/// Metrics drawn when neither the grid nor the command line names any.
pub const DEFAULT_METRICS: [&str; 8] = [
    "activation_distance_m",
    "activation_delay_s",
    "speed_excess_at_boq_mps",
    "max_decel_mps2",
    "max_jerk_mps3",
    "hard_brake_events",
    "min_ttc_s",
    "fuel_l",
];

/// Arguments of `v2x plot`.
#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// A sweep's output folder (with `results.csv` and `sweep.json`).
    pub dir: PathBuf,
    /// Column on the x axis (repeatable); replaces the grid's `[plot] x`.
    #[arg(long)]
    pub x: Vec<String>,
    /// Metric to plot (repeatable); replaces the grid's `[plot] metrics`.
    #[arg(long)]
    pub metric: Vec<String>,
}

/// `v2x plot`.
pub fn execute(args: PlotArgs) -> anyhow::Result<()> {
    let spec = PlotSpec {
        x: args.x,
        metrics: args.metric,
        ..PlotSpec::default()
    };
    let n = plot_dir(&args.dir, &spec)?;
    println!("{n} figure(s) in {}", args.dir.display());
    Ok(())
}

/// Draws the figures of the sweep in `dir` and writes `summary.csv`. Lists in
/// `spec` that are not empty replace the grid's `[plot]` choices. Returns the
/// number of figures (each as PNG and SVG).
pub fn plot_dir(dir: &Path, spec: &PlotSpec) -> anyhow::Result<usize> {
    let (table, manifest) = results::read_dir(dir)?;
    let d = Data::new(&table, &manifest)?;
    let pick = |cli: &Vec<String>, grid: &Vec<String>| -> Option<Vec<String>> {
        if !cli.is_empty() {
            Some(cli.clone())
        } else if !grid.is_empty() {
            Some(grid.clone())
        } else {
            None
        }
    };
    let xs = pick(&spec.x, &manifest.plot.x).unwrap_or_else(|| d.x_candidates());
    let metrics = pick(&spec.metrics, &manifest.plot.metrics).unwrap_or_else(|| {
        DEFAULT_METRICS
            .iter()
            .filter(|m| table.index(m).is_some())
            .map(|m| m.to_string())
            .collect()
    });
    let heat_metrics = pick(&spec.heatmap_metrics, &manifest.plot.heatmap_metrics)
        .unwrap_or_else(|| metrics.iter().take(3).cloned().collect());
    let heatmaps: Vec<[String; 2]> = if !spec.heatmaps.is_empty() {
        spec.heatmaps.clone()
    } else if !manifest.plot.heatmaps.is_empty() {
        manifest.plot.heatmaps.clone()
    } else {
        let mut out = Vec::new();
        for (i, a) in xs.iter().enumerate() {
            for b in &xs[i + 1..] {
                let (aa, ab) = (d.axis_of(a), d.axis_of(b));
                if aa.map(|x| &x.name) != ab.map(|x| &x.name) {
                    out.push([a.clone(), b.clone()]);
                }
            }
        }
        out
    };
    let mut n = 0;
    for x in &xs {
        for m in &metrics {
            if line::line_figure(&d, dir, x, m).with_context(|| format!("{m} against {x}"))? {
                n += 1;
            } else {
                eprintln!("v2x plot: no finite {m} against a numeric {x}: no figure");
            }
        }
    }
    for [x, y] in &heatmaps {
        for m in &heat_metrics {
            heat::heat_figure(&d, dir, x, y, m).with_context(|| format!("{m} over {x} and {y}"))?;
            n += 1;
        }
    }
    let mut all = metrics.clone();
    for m in &heat_metrics {
        if !all.contains(m) {
            all.push(m.clone());
        }
    }
    v2x_emulators::write_atomic(
        &dir.join(SUMMARY_CSV),
        &summary::summary(&d, &all)?.to_csv()?,
    )?;
    Ok(n)
}
