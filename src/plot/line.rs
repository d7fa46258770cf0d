//! Line plots: the mean of a metric over the seeds against one parameter,
//! with a band of its 95 % CI, one line per profile, one panel per
//! combination of the other varied parameters.

use super::data::{distinct, finite_cell, report_skipped, Data};
use super::stats::mean_ci95;
use super::style::{file_part, grid_shape, pad_range, profile_color, profile_label, tick};
use crate::render::{self, Figure};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::HashMap;
use std::path::Path;

/// One line of a line plot: `(x, mean, ci)` points in x order.
type Line = (String, RGBColor, Vec<(f64, f64, Option<f64>)>);

fn line_panels(d: &Data<'_>, x: &str, metric: &str) -> anyhow::Result<Vec<(String, Vec<Line>)>> {
    let xc = d.col(x)?;
    let mc = d.col(metric)?;
    let pcols = d.panel_columns(&[x]);
    let (keys, of_row) = d.panels(&pcols);
    let mut groups: HashMap<(usize, &str, String), Vec<f64>> = HashMap::new();
    let mut skipped = 0usize;
    for (r, row) in d.table.rows.iter().enumerate() {
        if let Some(v) = finite_cell(&row[mc], &mut skipped) {
            groups
                .entry((of_row[r], row[d.profile].as_str(), row[xc].clone()))
                .or_default()
                .push(v);
        }
    }
    report_skipped(metric, skipped);
    let xs: Vec<&str> = distinct(d.table, xc);
    let mut out = Vec::new();
    for (p, key) in keys.iter().enumerate() {
        let mut lines = Vec::new();
        for (i, prof) in d.profiles.iter().enumerate() {
            let mut pts: Vec<(f64, f64, Option<f64>)> = xs
                .iter()
                .filter_map(|xv| {
                    let vals = groups.get(&(p, prof.as_str(), xv.to_string()))?;
                    let (m, ci, _) = mean_ci95(vals)?;
                    let x: f64 = xv.parse().ok().filter(|x: &f64| x.is_finite())?;
                    Some((x, m, ci))
                })
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            if !pts.is_empty() {
                lines.push((profile_label(prof), profile_color(prof, i), pts));
            }
        }
        out.push((d.panel_label(&pcols, key), lines));
    }
    Ok(out)
}

/// A line figure: its title, axis descriptions and panels.
struct LineFigure<'a> {
    title: String,
    x_desc: &'a str,
    y_desc: &'a str,
    panels: Vec<(String, Vec<Line>)>,
}

impl Figure for LineFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        draw_lines(root, &self.title, self.x_desc, self.y_desc, &self.panels)
    }
}

fn draw_lines<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    panels: &[(String, Vec<Line>)],
) -> Result<(), String> {
    let e = render::err::<DB::ErrorType>;
    root.fill(&WHITE).map_err(e)?;
    let root = root.titled(title, ("sans-serif", 18)).map_err(e)?;
    let (rows, cols) = grid_shape(panels.len(), 3);
    let areas = root.split_evenly((rows, cols));
    for (area, (label, lines)) in areas.iter().zip(panels) {
        let all = lines.iter().flat_map(|l| l.2.iter());
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &(x, m, ci) in all {
            let c = ci.unwrap_or(0.0);
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(m - c);
            y1 = y1.max(m + c);
        }
        if lines.is_empty() {
            continue;
        }
        let (x0, x1) = if x1 > x0 { (x0, x1) } else { pad_range(x0, x1) };
        let (y0, y1) = pad_range(y0, y1);
        let mut chart = ChartBuilder::on(area)
            .caption(label, ("sans-serif", 13))
            .margin(8)
            .x_label_area_size(34)
            .y_label_area_size(56)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .x_label_formatter(&|v| tick(*v, x1 - x0))
            .y_label_formatter(&|v| tick(*v, y1 - y0))
            .label_style(("sans-serif", 12))
            .axis_desc_style(("sans-serif", 13))
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(e)?;
        for (_, color, pts) in lines {
            if pts.len() >= 2 && pts.iter().any(|p| p.2.is_some()) {
                let upper = pts.iter().map(|p| (p.0, p.1 + p.2.unwrap_or(0.0)));
                let lower = pts.iter().rev().map(|p| (p.0, p.1 - p.2.unwrap_or(0.0)));
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        upper.chain(lower).collect::<Vec<_>>(),
                        color.mix(0.18).filled(),
                    )))
                    .map_err(e)?;
            }
        }
        for (name, color, pts) in lines {
            let c = *color;
            chart
                .draw_series(
                    LineSeries::new(pts.iter().map(|p| (p.0, p.1)), c.stroke_width(2))
                        .point_size(3),
                )
                .map_err(e)?
                .label(name)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], c.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 12))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK.mix(0.3))
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)
}

/// Draws `metric` against `x`; `false` (nothing written) when no panel has
/// a finite point, e.g. when `x` is not numeric.
pub(super) fn line_figure(d: &Data<'_>, dir: &Path, x: &str, metric: &str) -> anyhow::Result<bool> {
    let panels = line_panels(d, x, metric)?;
    if panels.iter().all(|p| p.1.is_empty()) {
        return Ok(false);
    }
    let (rows, cols) = grid_shape(panels.len(), 3);
    let size = ((cols as u32 * 360).max(900), rows as u32 * 300 + 40);
    let title = format!(
        "{}: {metric} against {x} (mean ± 95 % CI over {} seeds)",
        d.manifest.scenario, d.manifest.seeds
    );
    let stem = dir.join(format!("line-{}-vs-{}", file_part(metric), file_part(x)));
    let figure = LineFigure {
        title,
        x_desc: x,
        y_desc: metric,
        panels,
    };
    render::save(&stem, size, &figure)?;
    Ok(true)
}
