//! The report's figures as SVG (plotters' SVG back-end, whose text needs no font files):
//! failures per trial per policy (the paper's Fig. 8: dots joined by dashed lines), GSR per
//! policy with its 95 % interval and the paper's figure, and GSR against object count for
//! density sweeps. Each is a pure function of its data returning the SVG text.

use crate::error::{Error, Result};
use crate::trial::metrics::Rate;
use plotters::coord::ranged1d::AsRangedCoord;
use plotters::prelude::*;

const SIZE: (u32, u32) = (900, 520);

fn plot_error<E: std::fmt::Debug>(e: E) -> Error {
    Error::Internal(format!("plotting: {e:?}"))
}

fn colour(i: usize) -> RGBColor {
    // Colour-blind-safe (Okabe-Ito), then plotters' palette.
    const OKABE_ITO: [RGBColor; 7] = [
        RGBColor(0, 114, 178),
        RGBColor(213, 94, 0),
        RGBColor(0, 158, 115),
        RGBColor(204, 121, 167),
        RGBColor(230, 159, 0),
        RGBColor(86, 180, 233),
        RGBColor(0, 0, 0),
    ];
    OKABE_ITO.get(i).copied().unwrap_or_else(|| {
        let (r, g, b) = Palette99::pick(i).rgb();
        RGBColor(r, g, b)
    })
}

/// An SVG of the report's size: a white page, `title`, axes `x` by `y`, and what `draw` adds.
fn svg_chart<X: AsRangedCoord, Y: AsRangedCoord>(
    title: &str,
    x: X,
    y: Y,
    legend_at: Option<SeriesLabelPosition>,
    draw: impl FnOnce(&mut ChartContext<'_, SVGBackend<'_>, Cartesian2d<X::CoordDescType, Y::CoordDescType>>) -> Result<()>,
) -> Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(16)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(x, y)
            .map_err(plot_error)?;
        draw(&mut chart)?;
        if let Some(at) = legend_at {
            legend(&mut chart, at)?;
        }
        root.present().map_err(plot_error)?;
    }
    Ok(svg)
}

fn legend<'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, SVGBackend<'a>, CT>,
    at: SeriesLabelPosition,
) -> Result<()> {
    chart
        .configure_series_labels()
        .position(at)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(plot_error)
}

fn most_failures(series: &[FailureSeries]) -> u64 {
    series
        .iter()
        .flat_map(|s| s.failures.iter().copied())
        .max()
        .unwrap_or(0)
}

/// One policy's failures in each trial, T1 first.
pub struct FailureSeries<'a> {
    pub label: &'a str,
    pub failures: &'a [u64],
}

/// Grasp failures against trial, one dashed line with dots per policy (the paper's Fig. 8).
pub fn failures_per_trial(title: &str, series: &[FailureSeries]) -> Result<String> {
    let trials = series.iter().map(|s| s.failures.len()).max().unwrap_or(0).max(1);
    // Whole failures on an integer axis, with head-room for the legend.
    let most = most_failures(series);
    let top = (most as f64 * 1.25).ceil() as i64 + 1;
    let (x, y) = (0.5f64..trials as f64 + 0.5, 0i64..top);
    svg_chart(title, x, y, Some(SeriesLabelPosition::UpperRight), |chart| {
        chart
            .configure_mesh()
            .x_desc("trial")
            .y_desc("grasp failures")
            .x_labels(trials)
            .x_label_formatter(&|x| format!("T{}", x.round() as i64))
            .disable_x_mesh()
            .draw()
            .map_err(plot_error)?;
        for (i, s) in series.iter().enumerate() {
            let c = colour(i);
            let points: Vec<(f64, i64)> = s
                .failures
                .iter()
                .enumerate()
                .map(|(t, &f)| (t as f64 + 1.0, f as i64))
                .collect();
            chart
                .draw_series(DashedLineSeries::new(points.clone(), 8, 5, c.stroke_width(2)))
                .map_err(plot_error)?
                .label(s.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            chart
                .draw_series(points.into_iter().map(|p| Circle::new(p, 5, c.filled())))
                .map_err(plot_error)?;
        }
        Ok(())
    })
}

/// Grasp failures as bars, a group per policy with a bar per trial, and the mean over trials
/// with plus and minus one standard deviation on top of each group (the paper's Fig. 9).
pub fn failures_bars(title: &str, series: &[FailureSeries]) -> Result<String> {
    let n = series.len().max(1);
    let most = most_failures(series);
    let top = (most as f64 * 1.25).ceil() + 1.0;
    let labels: Vec<String> = series.iter().map(|s| s.label.to_string()).collect();
    svg_chart(title, -0.5f64..n as f64 - 0.5, 0f64..top, None, |chart| {
        chart
            .configure_mesh()
            .y_desc("grasp failures (bars: T1, T2, ...; mean +- 1 sd)")
            .x_labels(n)
            .x_label_formatter(&|x| category(&labels, *x))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .disable_x_mesh()
            .draw()
            .map_err(plot_error)?;
        for (i, s) in series.iter().enumerate() {
            let c = colour(i);
            let k = s.failures.len().max(1) as f64;
            let width = 0.8 / k;
            let left = i as f64 - 0.4;
            chart
                .draw_series(s.failures.iter().enumerate().map(|(t, &f)| {
                    let x0 = left + t as f64 * width;
                    Rectangle::new(
                        [(x0 + 0.1 * width, 0.0), (x0 + 0.9 * width, f as f64)],
                        c.mix(0.8).filled(),
                    )
                }))
                .map_err(plot_error)?;
            let mean = s.failures.iter().sum::<u64>() as f64 / k;
            let sd = (s.failures.iter().map(|&f| (f as f64 - mean).powi(2)).sum::<f64>() / k).sqrt();
            chart
                .draw_series([ErrorBar::new_vertical(
                    i as f64,
                    (mean - sd).max(0.0),
                    mean,
                    mean + sd,
                    BLACK.stroke_width(2),
                    14,
                )])
                .map_err(plot_error)?;
        }
        Ok(())
    })
}

/// The label of the category at integer position `x` of a category axis; none between them.
fn category(labels: &[String], x: f64) -> String {
    let i = x.round();
    if (x - i).abs() < 1e-6 && i >= 0.0 {
        labels.get(i as usize).cloned().unwrap_or_default()
    } else {
        String::new()
    }
}

/// One bar: a policy's GSR with its interval, and the paper's figure (percent) if it has one.
pub struct GsrBar<'a> {
    pub label: &'a str,
    pub gsr: Rate,
    pub paper: Option<f64>,
}

/// GSR per policy: bars with 95 % interval error bars, the paper's figure as a black dash.
pub fn gsr_bars(title: &str, bars: &[GsrBar]) -> Result<String> {
    let n = bars.len().max(1);
    let labels: Vec<String> = bars.iter().map(|b| b.label.to_string()).collect();
    svg_chart(title, -0.5f64..n as f64 - 0.5, 0f64..105f64, None, |chart| {
        chart
            .configure_mesh()
            .y_desc("paper GSR % (95 % interval; black dash: the paper's figure)")
            .y_label_formatter(&|y| format!("{y:.0}"))
            .x_labels(n)
            .x_label_formatter(&|x| category(&labels, *x))
            .disable_x_mesh()
            .draw()
            .map_err(plot_error)?;
        for (i, b) in bars.iter().enumerate() {
            let x = i as f64;
            let c = colour(i);
            let pct = |v: f64| 100.0 * v;
            chart
                .draw_series([Rectangle::new(
                    [(x - 0.3, 0.0), (x + 0.3, pct(b.gsr.value))],
                    c.mix(0.8).filled(),
                )])
                .map_err(plot_error)?;
            chart
                .draw_series([ErrorBar::new_vertical(
                    x,
                    pct(b.gsr.ci95[0]),
                    pct(b.gsr.value),
                    pct(b.gsr.ci95[1]),
                    BLACK.stroke_width(2),
                    12,
                )])
                .map_err(plot_error)?;
            if let Some(p) = b.paper {
                chart
                    .draw_series([PathElement::new(
                        vec![(x - 0.35, p), (x + 0.35, p)],
                        BLACK.stroke_width(4),
                    )])
                    .map_err(plot_error)?;
            }
        }
        Ok(())
    })
}

/// One policy's GSR at each object count of a sweep.
pub struct SweepSeries<'a> {
    pub label: &'a str,
    pub points: Vec<(u32, Rate)>,
}

/// GSR against object count, a line per policy with 95 % interval error bars.
pub fn gsr_against_objects(title: &str, series: &[SweepSeries]) -> Result<String> {
    let most = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .max()
        .unwrap_or(1)
        .max(1) as f64;
    let (x, y) = (0f64..most * 1.08, 0f64..105f64);
    svg_chart(title, x, y, Some(SeriesLabelPosition::LowerLeft), |chart| {
        chart
            .configure_mesh()
            .x_desc("objects in the pile")
            .y_desc("paper GSR % (95 % interval)")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .draw()
            .map_err(plot_error)?;
        for (i, s) in series.iter().enumerate() {
            let c = colour(i);
            // Policies side by side at each count, so that their intervals do not overlap.
            let dx = most * 0.006 * (i as f64 - (series.len() as f64 - 1.0) / 2.0);
            let points: Vec<(f64, f64)> = s
                .points
                .iter()
                .map(|(n, r)| (*n as f64 + dx, 100.0 * r.value))
                .collect();
            chart
                .draw_series(LineSeries::new(points.clone(), c.stroke_width(2)))
                .map_err(plot_error)?
                .label(s.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            chart
                .draw_series(s.points.iter().map(|(n, r)| {
                    ErrorBar::new_vertical(
                        *n as f64 + dx,
                        100.0 * r.ci95[0],
                        100.0 * r.value,
                        100.0 * r.ci95[1],
                        c.stroke_width(2),
                        10,
                    )
                }))
                .map_err(plot_error)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(svg: &str) -> roxmltree::Document<'_> {
        roxmltree::Document::parse(svg).expect("well-formed SVG")
    }

    fn texts(doc: &roxmltree::Document) -> Vec<String> {
        doc.descendants()
            .filter(|n| n.has_tag_name("text"))
            .filter_map(|n| n.text().map(|t| t.trim().to_string()))
            .collect()
    }

    #[test]
    fn failures_plot_has_a_dot_per_trial_and_a_legend_entry_per_policy() {
        let svg = failures_per_trial(
            "Table I",
            &[
                FailureSeries {
                    label: "PMSGP",
                    failures: &[1, 2, 0, 3, 1],
                },
                FailureSeries {
                    label: "quality-argmax",
                    failures: &[9, 7, 8, 10, 6],
                },
            ],
        )
        .unwrap();
        let doc = parse(&svg);
        let circles = doc.descendants().filter(|n| n.has_tag_name("circle")).count();
        assert_eq!(circles, 10, "one dot per (policy, trial)");
        let t = texts(&doc);
        for want in ["Table I", "PMSGP", "quality-argmax", "T1", "T5", "grasp failures"] {
            assert!(t.iter().any(|s| s == want), "missing text {want:?} in {t:?}");
        }
    }

    #[test]
    fn failure_bars_have_a_bar_per_trial_and_heights_in_proportion() {
        let svg = failures_bars(
            "Table II",
            &[
                FailureSeries {
                    label: "pmsgp",
                    failures: &[2, 4, 0],
                },
                FailureSeries {
                    label: "dexnet4-style",
                    failures: &[8, 6, 7],
                },
            ],
        )
        .unwrap();
        let doc = parse(&svg);
        let mut heights: Vec<f64> = doc
            .descendants()
            .filter(|n| n.has_tag_name("rect"))
            .filter_map(|n| n.attribute("height")?.parse().ok())
            .filter(|&h: &f64| h > 0.0 && h < SIZE.1 as f64 - 1.0)
            .collect();
        heights.sort_by(f64::total_cmp);
        // Five bars with height (the zero one has none): 2, 4, 6, 7, 8 in proportion.
        assert_eq!(heights.len(), 5, "{heights:?}");
        assert!((heights[4] / heights[0] - 4.0).abs() < 0.05, "{heights:?}");
        let t = texts(&doc);
        assert!(t.iter().any(|s| s == "dexnet4-style"), "{t:?}");
    }

    #[test]
    fn gsr_bars_scale_to_percent_and_mark_the_paper_figure() {
        let bars = [
            GsrBar {
                label: "pmsgp",
                gsr: Rate::new(100, 107),
                paper: Some(93.5),
            },
            GsrBar {
                label: "no-tva",
                gsr: Rate::new(50, 200),
                paper: None,
            },
        ];
        let svg = gsr_bars("Table III", &bars).unwrap();
        let doc = parse(&svg);
        // Bar heights in pixels are proportional to GSR: 93.5 % against 25 %.
        let rects: Vec<f64> = doc
            .descendants()
            .filter(|n| n.has_tag_name("rect"))
            .filter_map(|n| n.attribute("height")?.parse().ok())
            .collect();
        let mut heights: Vec<f64> = rects.into_iter().filter(|&h| h < SIZE.1 as f64 - 1.0).collect();
        heights.sort_by(f64::total_cmp);
        let (low, high) = (heights[0], heights[heights.len() - 1]);
        assert!(((high / low) - (100.0 / 107.0) / 0.25).abs() < 0.1, "{low} {high}");
        let t = texts(&doc);
        assert!(
            t.iter().any(|s| s == "pmsgp") && t.iter().any(|s| s == "no-tva"),
            "{t:?}"
        );
    }

    #[test]
    fn sweep_plot_draws_a_line_per_policy() {
        let series = [
            SweepSeries {
                label: "pmsgp",
                points: vec![(10, Rate::new(10, 12)), (20, Rate::new(20, 30))],
            },
            SweepSeries {
                label: "random-antipodal",
                points: vec![(10, Rate::new(10, 20)), (20, Rate::new(20, 50))],
            },
        ];
        let svg = gsr_against_objects("sweep", &series).unwrap();
        let doc = parse(&svg);
        let lines = doc.descendants().filter(|n| n.has_tag_name("polyline")).count();
        assert!(lines >= 2, "{lines} polylines");
        let t = texts(&doc);
        assert!(t.iter().any(|s| s == "random-antipodal"), "{t:?}");
    }
}
