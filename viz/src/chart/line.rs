//! Line charts: one polyline per series (broken where a point is missing), error bars and a
//! marker at every point, series dodged sideways so error bars at one x stay apart.

use std::fmt::Write as _;

use super::*;

/// One drawable point of a line: screen-independent values, sd positive when present.
#[derive(Clone, Copy)]
struct LinePoint {
    x: f64,
    mean: f64,
    sd: Option<f64>,
}

/// The SVG text of a line chart.
pub fn line_chart_svg(chart: &LineChart) -> String {
    // Runs of drawable points per series: a point with a non-finite x or mean breaks the line.
    let runs: Vec<Vec<Vec<LinePoint>>> = chart
        .series
        .iter()
        .map(|series| {
            let mut points: Vec<(f64, Stat)> = series.points.clone();
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut runs: Vec<Vec<LinePoint>> = vec![Vec::new()];
            for (x, stat) in points {
                if x.is_finite() && stat.mean.is_finite() {
                    let sd = stat.sd.abs();
                    let sd = (sd.is_finite() && sd > 0.0).then(|| clamp(sd));
                    runs.last_mut().expect("never empty").push(LinePoint { x: clamp(x), mean: clamp(stat.mean), sd });
                } else if !runs.last().expect("never empty").is_empty() {
                    runs.push(Vec::new());
                }
            }
            runs.retain(|r| !r.is_empty());
            runs
        })
        .collect();
    let all: Vec<LinePoint> = runs.iter().flatten().flatten().copied().collect();
    let non_negative = all.iter().all(|p| p.mean >= 0.0);
    let low_of = |p: &LinePoint| {
        let low = p.mean - p.sd.unwrap_or(0.0);
        if non_negative {
            low.max(0.0)
        } else {
            low
        }
    };

    let (x_lo, x_hi) = data_range(all.iter().map(|p| p.x));
    let (y_lo, y_hi) = data_range(all.iter().flat_map(|p| [low_of(p), p.mean + p.sd.unwrap_or(0.0), p.mean]));
    let y_axis = NiceAxis::padded(y_lo, y_hi, 5);
    let y_tick_labels: Vec<String> = y_axis.ticks.iter().map(|&t| y_axis.label(t)).collect();
    let y_tick_width = y_tick_labels.iter().map(|l| text_width(l, TICK_SIZE)).fold(0.0, f64::max);

    let y_label_band = if chart.y_label.trim().is_empty() { 10.0 } else { 32.0 };
    let left = y_label_band + y_tick_width + 12.0;
    let legend_items: Vec<LegendItem> = chart
        .series
        .iter()
        .enumerate()
        .map(|(i, s)| LegendItem { name: shorten(&s.name), color: series_color(i), marker: Some(i) })
        .collect();
    let (legend, plot_width) = place_legend(&legend_items, left, 0.0);

    // The x ticks: as many as fit without their labels touching.
    let mut target = ((plot_width / 80.0) as usize).clamp(2, 10);
    let x_axis = loop {
        let axis = NiceAxis::padded(x_lo, x_hi, target);
        let spacing = plot_width * axis.step / (axis.hi - axis.lo);
        let widest = axis.ticks.iter().map(|&t| text_width(&axis.label(t), TICK_SIZE)).fold(0.0, f64::max);
        if widest + 12.0 <= spacing || target <= 2 {
            break axis;
        }
        target -= 1;
    };
    // Whole-number x values (counts such as the number of robot types) get whole-number ticks.
    let whole = chart.series.iter().flat_map(|s| s.points.iter()).all(|(x, _)| !x.is_finite() || x.fract() == 0.0);
    let x_axis = if whole && x_axis.step < 1.0 {
        NiceAxis { ticks: ticks_within(x_axis.lo, x_axis.hi, 1.0), step: 1.0, ..x_axis }
    } else {
        x_axis
    };

    let title_band = if chart.title.trim().is_empty() { 14.0 } else { 40.0 };
    let top = title_band + legend.top_band();
    let plot_height = PLOT_HEIGHT.max(legend.right_height() - 8.0);
    let bottom = top + plot_height;
    let x_label_band = if chart.x_label.trim().is_empty() { 0.0 } else { LABEL_SIZE + 12.0 };
    let width = figure_width(left + plot_width + legend.right_band() + RIGHT_PAD, &chart.title);
    let height = (bottom + 8.0 + TICK_SIZE + 8.0 + x_label_band + 8.0).ceil();

    let x = Scale { d0: x_axis.lo, d1: x_axis.hi, r0: left, r1: left + plot_width };
    let y = Scale { d0: y_axis.lo, d1: y_axis.hi, r0: bottom, r1: top };
    let mut svg = Svg::new(width, height, &chart.title);
    svg.title(&chart.title, left, plot_width, width);
    svg.y_grid_and_ticks(&y_axis, &y_tick_labels, y, left, plot_width);
    for &t in &x_axis.ticks {
        let tx = x.map(t);
        svg.line(tx, top, tx, bottom, GRID_COLOR, 1.0, "grid");
        svg.line(tx, bottom, tx, bottom + 4.0, AXIS_COLOR, 1.0, "axis");
        svg.text(tx, bottom + 8.0 + TICK_SIZE, TICK_SIZE, "middle", TEXT_COLOR, "", "tick-label", &x_axis.label(t));
    }
    if !chart.y_label.trim().is_empty() {
        svg.y_label(&chart.y_label, 8.0 + LABEL_SIZE * 0.8, top + plot_height / 2.0);
    }
    if !chart.x_label.trim().is_empty() {
        let ly = bottom + 8.0 + TICK_SIZE + 8.0 + LABEL_SIZE;
        svg.text(left + plot_width / 2.0, ly, LABEL_SIZE, "middle", TEXT_COLOR, "", "x-label", &chart.x_label);
    }
    svg.line(left, top, left, bottom, AXIS_COLOR, 1.0, "axis");
    svg.line(left, bottom, left + plot_width, bottom, AXIS_COLOR, 1.0, "axis");
    if !non_negative && y_axis.lo < 0.0 && y_axis.hi > 0.0 {
        let zero = y.map(0.0);
        svg.line(left, zero, left + plot_width, zero, "#999999", 1.0, "axis");
    }

    // Series are dodged sideways by a few pixels so error bars at the same x stay apart.
    let dodge = |s: usize| (s as f64 - (runs.len() as f64 - 1.0) / 2.0) * LINE_DODGE;
    for (s, series_runs) in runs.iter().enumerate() {
        let color = series_color(s);
        let shift = dodge(s);
        let _ = writeln!(svg.out, "<g class=\"series\">");
        for p in series_runs.iter().flatten() {
            let Some(sd) = p.sd else { continue };
            let (cx, cap) = (x.map(p.x) + shift, 4.0);
            let (y_low, y_high) = (y.map(low_of(p)), y.map(p.mean + sd));
            let _ = writeln!(
                svg.out,
                "<path class=\"errorbar\" d=\"M{cx} {yl}V{yh}M{c0} {yl}H{c1}M{c0} {yh}H{c1}\" fill=\"none\" stroke=\"{color}\" stroke-width=\"1.2\"/>",
                cx = num(cx),
                yl = num(y_low),
                yh = num(y_high),
                c0 = num(cx - cap),
                c1 = num(cx + cap),
            );
        }
        for run in series_runs.iter().filter(|r| r.len() > 1) {
            let points: Vec<String> =
                run.iter().map(|p| format!("{},{}", num(x.map(p.x) + shift), num(y.map(p.mean)))).collect();
            let _ = writeln!(
                svg.out,
                "<polyline class=\"line\" points=\"{}\" fill=\"none\" stroke=\"{color}\" stroke-width=\"2\" stroke-linejoin=\"round\" stroke-linecap=\"round\"/>",
                points.join(" ")
            );
        }
        for p in series_runs.iter().flatten() {
            svg.marker(s, x.map(p.x) + shift, y.map(p.mean), color);
        }
        svg.out.push_str("</g>\n");
    }
    if all.is_empty() {
        svg.no_data(left + plot_width / 2.0, top + plot_height / 2.0);
    }
    svg.legend(&legend, &legend_items, left, plot_width, title_band, top);
    svg.finish()
}

/// The smallest and largest of `values`, widened when they are (nearly) equal; `(0, 1)` when
/// there are none.
fn data_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if lo > hi {
        return (0.0, 1.0);
    }
    let magnitude = lo.abs().max(hi.abs());
    if hi - lo > magnitude * 1e-9 && hi - lo > 1e-300 {
        (lo, hi)
    } else if magnitude > 1e-300 {
        (lo - magnitude * 0.1, hi + magnitude * 0.1)
    } else {
        (lo - 1.0, hi + 1.0)
    }
}
