//! A campaign's figures (PNG, with the axes and colours of `fly`'s plots):
//! - `cdf-SCRIPT.png`: each criterion's empirical distribution over the
//!   cases that flew the script, its bound as a dashed line;
//! - `dispersion-PARAM.png`: each case's worst criterion (measured / bound,
//!   1 is the bound) against the dispersed value, passing cases blue,
//!   failing ones orange.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::results::{Table, Verdict};
use crate::fly::plot::{range, PlotResult, BLUE_, GREY_, ORANGE_};

/// The worst-criterion axis ends here; larger ratios (and ∞: a figure that
/// does not exist, a diverged flight) are drawn at the top.
const RATIO_CAP: f64 = 3.0;

/// A file name for a script or parameter name.
fn file_name(prefix: &str, name: &str) -> String {
    let clean: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("{prefix}-{clean}.png")
}

/// Write every figure into `dir`; the paths written.
///
/// # Errors
/// A figure that cannot be drawn or written (e.g. no usable font).
pub fn write_all(dir: &Path, t: &Table) -> Result<Vec<PathBuf>, Box<dyn std::error::Error>> {
    let mut written = Vec::new();
    let mut scripts: Vec<&str> = t.criteria.iter().map(|c| c.script.as_str()).collect();
    scripts.dedup();
    for script in scripts {
        let p = dir.join(file_name("cdf", script));
        cdfs(&p, t, script)?;
        written.push(p);
    }
    for (k, d) in t.dispersions.iter().enumerate() {
        let p = dir.join(file_name("dispersion", &d.param));
        against(&p, t, k)?;
        written.push(p);
    }
    Ok(written)
}

fn cdfs(path: &Path, t: &Table, script: &str) -> PlotResult {
    let cols: Vec<usize> = (0..t.criteria.len())
        .filter(|&k| t.criteria[k].script == script)
        .collect();
    let ncols = 2usize;
    let nrows = cols.len().div_ceil(ncols).max(1);
    let root = BitMapBackend::new(path, (1200, 300 * nrows as u32 + 40)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(
        &format!("{script}: criteria over the campaign's cases (dashed: the bound)"),
        ("sans-serif", 22),
    )?;
    let areas = root.split_evenly((nrows, ncols));
    for (area, &k) in areas.iter().zip(&cols) {
        let c = &t.criteria[k];
        let mut v: Vec<f64> = t.rows.iter().filter_map(|r| r.criteria[k]).collect();
        let missing = v.iter().filter(|x| !x.is_finite()).count();
        v.retain(|x| x.is_finite());
        v.sort_by(f64::total_cmp);
        let total = (v.len() + missing).max(1) as f64;
        let (lo, hi) = range(v.iter().copied().chain([c.bound]));
        let caption = if missing > 0 {
            format!("{} ({missing} without a figure)", c.name)
        } else {
            c.name.clone()
        };
        let mut chart = ChartBuilder::on(area)
            .caption(caption, ("sans-serif", 15))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(45)
            .build_cartesian_2d(lo..hi, 0.0..1.0)?;
        chart
            .configure_mesh()
            .x_desc(c.unit.as_str())
            .y_desc("fraction of cases")
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
        // the empirical CDF as a staircase
        let mut pts = vec![(lo, 0.0)];
        for (i, x) in v.iter().enumerate() {
            pts.push((*x, i as f64 / total));
            pts.push((*x, (i + 1) as f64 / total));
        }
        pts.push((hi, v.len() as f64 / total));
        chart.draw_series(LineSeries::new(pts, BLUE_.stroke_width(2)))?;
        chart.draw_series(DashedLineSeries::new(
            [(c.bound, 0.0), (c.bound, 1.0)],
            6,
            4,
            GREY_.stroke_width(2),
        ))?;
    }
    root.present()?;
    Ok(())
}

fn against(path: &Path, t: &Table, k: usize) -> PlotResult {
    let d = &t.dispersions[k];
    let pts: Vec<(f64, f64, bool)> = t
        .rows
        .iter()
        .filter(|r| r.verdict != Verdict::Error)
        .filter_map(|r| {
            let v = r.values[k]?;
            let q = r.worst_ratio.unwrap_or(f64::INFINITY).min(RATIO_CAP);
            Some((v, q, r.verdict == Verdict::Pass))
        })
        .collect();
    let (lo, hi) = range(pts.iter().map(|p| p.0));
    let root = BitMapBackend::new(path, (1000, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let units = if d.units == "-" {
        String::new()
    } else {
        format!(" ({})", d.units)
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{}: worst criterion per case (≤ 1 passes; blue pass, orange fail)",
                d.param
            ),
            ("sans-serif", 18),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(lo..hi, 0.0..RATIO_CAP * 1.05)?;
    chart
        .configure_mesh()
        .x_desc(format!("{}{units}", d.param))
        .y_desc("measured / bound")
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    chart.draw_series(DashedLineSeries::new(
        [(lo, 1.0), (hi, 1.0)],
        6,
        4,
        GREY_.stroke_width(2),
    ))?;
    for (pass, color) in [(true, BLUE_), (false, ORANGE_)] {
        chart.draw_series(
            pts.iter()
                .filter(|p| p.2 == pass)
                .map(|p| Circle::new((p.0, p.1), 3, color.mix(0.7).filled())),
        )?;
    }
    root.present()?;
    Ok(())
}
