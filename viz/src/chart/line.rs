//! Line charts: one polyline per series (broken where a point is missing), error bars and a
//! marker at every point, series dodged sideways so error bars at one x stay apart.

use std::fmt::Write as _;

use super::{
    clamp, figure_width, left_margin, num, place_legend, series_color, shorten, text_width, tick_labels, ticks_within,
    Bands, Legend, LegendItem, LineChart, NiceAxis, Scale, Stat, Svg, AXIS_COLOR, GRID_COLOR, LABEL_SIZE, LINE_DODGE,
    RIGHT_PAD, TEXT_COLOR, TICK_SIZE,
};

/// One drawable point of a line: screen-independent values, sd positive when present.
#[derive(Clone, Copy)]
struct LinePoint {
    x: f64,
    mean: f64,
    sd: Option<f64>,
}

/// Runs of drawable points per series, in x order: a point with a non-finite x or mean breaks
/// the line.
fn line_runs(chart: &LineChart) -> Vec<Vec<Vec<LinePoint>>> {
    chart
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
        .collect()
}

/// The lower end of a point's error bar, at 0 at the lowest when no mean is negative.
fn low_of(p: &LinePoint, non_negative: bool) -> f64 {
    let low = p.mean - p.sd.unwrap_or(0.0);
    if non_negative {
        low.max(0.0)
    } else {
        low
    }
}

/// The x axis over `x_lo..x_hi`: as many ticks as fit without their labels touching, whole
/// numbers when every x is one (counts such as the number of robot types).
fn x_axis(chart: &LineChart, x_lo: f64, x_hi: f64, plot_width: f64) -> NiceAxis {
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
    let whole = chart.series.iter().flat_map(|s| s.points.iter()).all(|(x, _)| !x.is_finite() || x.fract() == 0.0);
    if whole && x_axis.step < 1.0 {
        NiceAxis { ticks: ticks_within(x_axis.lo, x_axis.hi, 1.0), step: 1.0, ..x_axis }
    } else {
        x_axis
    }
}

/// Where everything of a line chart goes.
struct LineLayout {
    x_axis: NiceAxis,
    y_axis: NiceAxis,
    y_tick_labels: Vec<String>,
    legend_items: Vec<LegendItem>,
    legend: Legend,
    left: f64,
    plot_width: f64,
    bands: Bands,
    width: f64,
    height: f64,
}

impl LineLayout {
    /// The axes over the points `all` (with their error bars), the margins as wide as the
    /// tick labels and legend need, the figure at least [`MIN_WIDTH`](super::MIN_WIDTH) wide.
    fn new(chart: &LineChart, all: &[LinePoint], non_negative: bool) -> LineLayout {
        let (x_lo, x_hi) = data_range(all.iter().map(|p| p.x));
        let (y_lo, y_hi) =
            data_range(all.iter().flat_map(|p| [low_of(p, non_negative), p.mean + p.sd.unwrap_or(0.0), p.mean]));
        let y_axis = NiceAxis::padded(y_lo, y_hi, 5);
        let (y_tick_labels, y_tick_width) = tick_labels(&y_axis);
        let left = left_margin(&chart.y_label, y_tick_width);
        let legend_items: Vec<LegendItem> = chart
            .series
            .iter()
            .enumerate()
            .map(|(i, s)| LegendItem { name: shorten(&s.name), color: series_color(i), marker: Some(i) })
            .collect();
        let (legend, plot_width) = place_legend(&legend_items, left, 0.0);
        let x_axis = x_axis(chart, x_lo, x_hi, plot_width);
        let bands = Bands::new(&chart.title, &legend);
        let x_label_band = if chart.x_label.trim().is_empty() { 0.0 } else { LABEL_SIZE + 12.0 };
        let width = figure_width(left + plot_width + legend.right_band() + RIGHT_PAD, &chart.title);
        let height = (bands.bottom + 8.0 + TICK_SIZE + 8.0 + x_label_band + 8.0).ceil();
        LineLayout { x_axis, y_axis, y_tick_labels, legend_items, legend, left, plot_width, bands, width, height }
    }
}

/// The SVG text of a line chart.
pub fn line_chart_svg(chart: &LineChart) -> String {
    let runs = line_runs(chart);
    let all: Vec<LinePoint> = runs.iter().flatten().flatten().copied().collect();
    let non_negative = all.iter().all(|p| p.mean >= 0.0);
    let layout = LineLayout::new(chart, &all, non_negative);
    let (left, plot_width, y_axis) = (layout.left, layout.plot_width, &layout.y_axis);
    let Bands { title_band, top, plot_height, bottom } = layout.bands;
    let x = Scale { d0: layout.x_axis.lo, d1: layout.x_axis.hi, r0: left, r1: left + plot_width };
    let y = Scale { d0: y_axis.lo, d1: y_axis.hi, r0: bottom, r1: top };
    let mut svg = Svg::new(layout.width, layout.height, &chart.title);
    svg.title(&chart.title, left, plot_width, layout.width);
    svg.y_grid_and_ticks(y_axis, &layout.y_tick_labels, y, left, plot_width);
    draw_x_ticks(&mut svg, &layout.x_axis, x, top, bottom);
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
        draw_series(&mut svg, s, series_runs, (x, y), dodge(s), non_negative);
    }
    if all.is_empty() {
        svg.no_data(left + plot_width / 2.0, top + plot_height / 2.0);
    }
    svg.legend(&layout.legend, &layout.legend_items, left, plot_width, title_band, top);
    svg.finish()
}

/// The vertical gridlines, tick marks and tick labels of the x axis.
fn draw_x_ticks(svg: &mut Svg, x_axis: &NiceAxis, x: Scale, top: f64, bottom: f64) {
    for &t in &x_axis.ticks {
        let tx = x.map(t);
        svg.line(tx, top, tx, bottom, GRID_COLOR, 1.0, "grid");
        svg.line(tx, bottom, tx, bottom + 4.0, AXIS_COLOR, 1.0, "axis");
        svg.text(tx, bottom + 8.0 + TICK_SIZE, TICK_SIZE, "middle", TEXT_COLOR, "", "tick-label", &x_axis.label(t));
    }
}

/// Series `s` as one group: its error bars, its lines (runs of two points or more), its
/// markers, all moved `shift` pixels sideways.
fn draw_series(
    svg: &mut Svg,
    s: usize,
    runs: &[Vec<LinePoint>],
    (x, y): (Scale, Scale),
    shift: f64,
    non_negative: bool,
) {
    let color = series_color(s);
    let _ = writeln!(svg.out, "<g class=\"series\">");
    for p in runs.iter().flatten() {
        let Some(sd) = p.sd else { continue };
        let (cx, cap) = (x.map(p.x) + shift, 4.0);
        let (y_low, y_high) = (y.map(low_of(p, non_negative)), y.map(p.mean + sd));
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
    for run in runs.iter().filter(|r| r.len() > 1) {
        let points: Vec<String> =
            run.iter().map(|p| format!("{},{}", num(x.map(p.x) + shift), num(y.map(p.mean)))).collect();
        let _ = writeln!(
            svg.out,
            "<polyline class=\"line\" points=\"{}\" fill=\"none\" stroke=\"{color}\" stroke-width=\"2\" stroke-linejoin=\"round\" stroke-linecap=\"round\"/>",
            points.join(" ")
        );
    }
    for p in runs.iter().flatten() {
        svg.marker(s, x.map(p.x) + shift, y.map(p.mean), color);
    }
    svg.out.push_str("</g>\n");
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
