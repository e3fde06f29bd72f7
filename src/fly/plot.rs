//! PNG plots of a flight in the spirit of the seed's figures 3–5:
//! `references.png` (commands, prefiltered references and responses),
//! `estimates.png` (α, β, q_s, r_s against their observer estimates) and
//! `controls.png` (u1–u3, effector commands and positions). Degrees on the
//! axes: these are for people.

use std::path::Path;

use plotters::prelude::*;

use super::record::Record;
use super::report::Outcome;

pub(crate) type PlotResult = Result<(), Box<dyn std::error::Error>>;

const SIZE: (u32, u32) = (1200, 900);
/// Points per series; longer records are thinned by a stride.
const MAX_POINTS: usize = 3000;
const DEG: f64 = 180.0 / std::f64::consts::PI;

/// One line of a panel: label, colour, value of a record.
struct Line<'a> {
    label: &'a str,
    color: RGBColor,
    dashed: bool,
    value: &'a dyn Fn(&Record) -> f64,
}

struct Panel<'a> {
    title: &'a str,
    unit: &'a str,
    lines: Vec<Line<'a>>,
}

pub(crate) const BLUE_: RGBColor = RGBColor(31, 119, 180);
pub(crate) const ORANGE_: RGBColor = RGBColor(255, 127, 14);
pub(crate) const GREEN_: RGBColor = RGBColor(44, 160, 44);
pub(crate) const GREY_: RGBColor = RGBColor(120, 120, 120);

fn thinned(records: &[Record]) -> Vec<&Record> {
    let stride = records.len().div_ceil(MAX_POINTS).max(1);
    let mut v: Vec<&Record> = records.iter().step_by(stride).collect();
    if let Some(last) = records.last() {
        if v.last().is_none_or(|r| r.t_s != last.t_s) {
            v.push(last);
        }
    }
    v
}

/// A padded axis range over the finite values ((-1, 1) when there are none).
pub(crate) fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    if hi - lo < 1e-9 {
        return (lo - 1.0, hi + 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-6 + lo.abs().max(hi.abs()) * 1e-3);
    (lo - pad, hi + pad)
}

fn draw(path: &Path, title: &str, records: &[Record], panels: &[Panel<'_>]) -> PlotResult {
    let pts = thinned(records);
    let t_end = pts.last().map_or(1.0, |r| r.t_s).max(1e-3);
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 22))?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, panel) in areas.iter().zip(panels) {
        let (lo, hi) = range(
            panel
                .lines
                .iter()
                .flat_map(|l| pts.iter().map(move |r| (l.value)(r))),
        );
        let mut chart = ChartBuilder::on(area)
            .caption(panel.title, ("sans-serif", 16))
            .margin(6)
            .x_label_area_size(28)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc(panel.unit)
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
        for l in &panel.lines {
            let data = pts
                .iter()
                .map(|r| (r.t_s, (l.value)(r)))
                .filter(|(_, v)| v.is_finite());
            let color = l.color;
            if l.dashed {
                chart
                    .draw_series(DashedLineSeries::new(data, 6, 4, color.stroke_width(2)))?
                    .label(l.label)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                    });
            } else {
                chart
                    .draw_series(LineSeries::new(data, color.stroke_width(2)))?
                    .label(l.label)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                    });
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()?;
    }
    root.present()?;
    Ok(())
}

fn line<'a>(
    label: &'a str,
    color: RGBColor,
    dashed: bool,
    value: &'a dyn Fn(&Record) -> f64,
) -> Line<'a> {
    Line {
        label,
        color,
        dashed,
        value,
    }
}

/// Write the three figures into `dir`; `signals` names the law's signals
/// in the records (a signal the law does not publish draws no line).
///
/// # Errors
/// A figure that cannot be drawn or written (e.g. no usable font).
pub fn write_all(dir: &Path, o: &Outcome, records: &[Record], signals: &[&str]) -> PlotResult {
    let head = |what: &str| format!("{} — {what} ({}, {} Hz)", o.name, o.airframe, o.loop_hz);
    // the law's signal `name` of a record, NaN (not drawn) when it has none
    let law = |name: &str| {
        let i = signals.iter().position(|s| *s == name);
        move |r: &Record| i.map_or(f64::NAN, |i| r.law[i])
    };
    let (alpha_r, alpha_y) = (law("alpha_r_rad"), law("alpha_y_rad"));
    let (beta_r, beta_y) = (law("beta_r_rad"), law("beta_y_rad"));
    let (alpha_hat, beta_hat) = (law("alpha_yhat_rad"), law("beta_yhat_rad"));
    let (qs_est, minus_rs_est) = (law("qs_hat_radps"), law("minus_rs_hat_radps"));
    let ps = law("ps_radps");

    let a_cmd = |r: &Record| r.cmd[0] * DEG;
    let a_ref = |r: &Record| alpha_r(r) * DEG;
    let a = |r: &Record| alpha_y(r) * DEG;
    let b_cmd = |r: &Record| r.cmd[1] * DEG;
    let b_ref = |r: &Record| beta_r(r) * DEG;
    let b = |r: &Record| beta_y(r) * DEG;
    let p_cmd = |r: &Record| r.cmd[2] * DEG;
    let p = |r: &Record| ps(r) * DEG;
    let ea = |r: &Record| (alpha_y(r) - alpha_r(r)) * DEG;
    let eb = |r: &Record| (beta_y(r) - beta_r(r)) * DEG;
    draw(
        &dir.join("references.png"),
        &head("references and responses"),
        records,
        &[
            Panel {
                title: "angle of attack α",
                unit: "deg",
                lines: vec![
                    line("α command", GREY_, true, &a_cmd),
                    line("r_α (prefiltered)", ORANGE_, true, &a_ref),
                    line("α", BLUE_, false, &a),
                ],
            },
            Panel {
                title: "sideslip β",
                unit: "deg",
                lines: vec![
                    line("β command", GREY_, true, &b_cmd),
                    line("r_β (prefiltered)", ORANGE_, true, &b_ref),
                    line("β", BLUE_, false, &b),
                ],
            },
            Panel {
                title: "stability-axis roll rate p_s",
                unit: "deg/s",
                lines: vec![
                    line("p_s command", GREY_, true, &p_cmd),
                    line("p_s", BLUE_, false, &p),
                ],
            },
            Panel {
                title: "tracking errors against the prefiltered references",
                unit: "deg",
                lines: vec![
                    line("α − r_α", BLUE_, false, &ea),
                    line("β − r_β", ORANGE_, false, &eb),
                ],
            },
        ],
    )?;

    let a_hat = |r: &Record| alpha_hat(r) * DEG;
    let b_hat = |r: &Record| beta_hat(r) * DEG;
    let qs = |r: &Record| r.omega_stab_true[1] * DEG;
    let qs_hat = |r: &Record| qs_est(r) * DEG;
    let rs = |r: &Record| r.omega_stab_true[2] * DEG;
    let rs_hat = |r: &Record| -minus_rs_est(r) * DEG;
    draw(
        &dir.join("estimates.png"),
        &head("states and observer estimates"),
        records,
        &[
            Panel {
                title: "α (measured) and its estimate",
                unit: "deg",
                lines: vec![
                    line("α", BLUE_, false, &a),
                    line("α estimate", ORANGE_, true, &a_hat),
                ],
            },
            Panel {
                title: "β (measured) and its estimate",
                unit: "deg",
                lines: vec![
                    line("β", BLUE_, false, &b),
                    line("β estimate", ORANGE_, true, &b_hat),
                ],
            },
            Panel {
                title: "q_s (true) and its estimate",
                unit: "deg/s",
                lines: vec![
                    line("q_s", BLUE_, false, &qs),
                    line("q_s estimate", ORANGE_, true, &qs_hat),
                ],
            },
            Panel {
                title: "r_s (true) and its estimate",
                unit: "deg/s",
                lines: vec![
                    line("r_s", BLUE_, false, &rs),
                    line("r_s estimate", ORANGE_, true, &rs_hat),
                ],
            },
        ],
    )?;

    let u1 = |r: &Record| r.u[0];
    let u2 = |r: &Record| r.u[1];
    let u3 = |r: &Record| r.u[2];
    let e_c = |r: &Record| r.surf_cmd[0] * DEG;
    let e_p = |r: &Record| r.surf_pos[0] * DEG;
    let a_c = |r: &Record| r.surf_cmd[1] * DEG;
    let a_p = |r: &Record| r.surf_pos[1] * DEG;
    let r_c = |r: &Record| r.surf_cmd[2] * DEG;
    let r_p = |r: &Record| r.surf_pos[2] * DEG;
    let mut panels = vec![Panel {
        title: "control signals u = dω_s/dt",
        unit: "rad/s²",
        lines: vec![
            line("u1 (roll)", BLUE_, false, &u1),
            line("u2 (pitch)", ORANGE_, false, &u2),
            line("u3 (yaw)", GREEN_, false, &u3),
        ],
    }];
    if o.airframe != "ideal" {
        panels.push(Panel {
            title: "effectors: commanded (dashed) and actual",
            unit: "deg",
            lines: vec![
                line("elevator cmd", BLUE_, true, &e_c),
                line("elevator", BLUE_, false, &e_p),
                line("aileron cmd", ORANGE_, true, &a_c),
                line("aileron", ORANGE_, false, &a_p),
                line("rudder cmd", GREEN_, true, &r_c),
                line("rudder", GREEN_, false, &r_p),
            ],
        });
    }
    draw(
        &dir.join("controls.png"),
        &head("control signals"),
        records,
        &panels,
    )
}

/// One law's flight in an overlay.
#[derive(Debug, Clone, Copy)]
pub struct OverlayRun<'a> {
    pub label: &'a str,
    pub records: &'a [Record],
}

/// Colours of the laws in an overlay, in order (then repeated).
const LAW_COLORS: [RGBColor; 6] = [
    BLUE_,
    RGBColor(214, 39, 40),
    GREEN_,
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
];

/// `backstep compare`'s figure of one script: the commands (grey, dashed)
/// and every law's true α, β, p_s, then every law's surface positions.
///
/// # Errors
/// The figure cannot be drawn or written (e.g. no usable font).
pub fn write_overlay(path: &Path, script: &str, runs: &[OverlayRun<'_>]) -> PlotResult {
    type Get = fn(&Record) -> f64;
    let panels: [(&str, &str, Option<Get>, Get); 6] = [
        ("angle of attack α", "deg", Some(|r| r.cmd[0] * DEG), |r| {
            r.alpha_true * DEG
        }),
        ("sideslip β", "deg", Some(|r| r.cmd[1] * DEG), |r| {
            r.beta_true * DEG
        }),
        (
            "stability-axis roll rate p_s",
            "deg/s",
            Some(|r| r.cmd[2] * DEG),
            |r| r.omega_stab_true[0] * DEG,
        ),
        ("elevator position", "deg", None, |r| r.surf_pos[0] * DEG),
        ("aileron position", "deg", None, |r| r.surf_pos[1] * DEG),
        ("rudder position", "deg", None, |r| r.surf_pos[2] * DEG),
    ];
    let thin: Vec<Vec<&Record>> = runs.iter().map(|r| thinned(r.records)).collect();
    let t_end = thin
        .iter()
        .filter_map(|p| p.last().map(|r| r.t_s))
        .fold(1e-3, f64::max);
    let root = BitMapBackend::new(path, (1200, 1500)).into_drawing_area();
    root.fill(&WHITE)?;
    let labels: Vec<&str> = runs.iter().map(|r| r.label).collect();
    let root = root.titled(
        &format!("{script} — {} (true responses)", labels.join(", ")),
        ("sans-serif", 22),
    )?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, (title, unit, reference, value)) in areas.iter().zip(panels) {
        let (lo, hi) = range(thin.iter().flat_map(|pts| {
            pts.iter()
                .flat_map(move |r| [Some(value(r)), reference.map(|f| f(r))])
                .flatten()
        }));
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 16))
            .margin(6)
            .x_label_area_size(28)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc(unit)
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
        if let (Some(f), Some(pts)) = (reference, thin.first()) {
            chart
                .draw_series(DashedLineSeries::new(
                    pts.iter().map(|r| (r.t_s, f(r))),
                    6,
                    4,
                    GREY_.stroke_width(2),
                ))?
                .label("command")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], GREY_.stroke_width(2))
                });
        }
        for (k, (run, pts)) in runs.iter().zip(&thin).enumerate() {
            let color = LAW_COLORS[k % LAW_COLORS.len()];
            chart
                .draw_series(LineSeries::new(
                    pts.iter()
                        .map(|r| (r.t_s, value(r)))
                        .filter(|(_, v)| v.is_finite()),
                    color.stroke_width(2),
                ))?
                .label(run.label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()?;
    }
    root.present()?;
    Ok(())
}
