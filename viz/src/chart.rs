//! SVG charts for experiment results.
//!
//! Both charts are written as plain SVG 1.1 text: a white background, a title, axes with
//! "nice" ticks (steps of 1, 2 or 5 times a power of ten) and light gridlines, error bars of
//! one standard deviation and a legend placed outside the plot area (above it when it fits on
//! one row, to its right otherwise). Colours come from the Okabe-Ito palette, which stays
//! distinguishable for colour-blind readers; line charts also give every series its own marker.
//!
//! The text is a pure function of the chart: no clock, no randomness, numbers written with two
//! decimals at most, so the same chart gives the same bytes. Degenerate charts (no groups, no
//! series, all values zero, NaN or infinite values) give a valid picture, never a panic:
//! non-finite means draw nothing and a non-finite standard deviation draws no error bar.
//!
//! Elements carry a `class` so the pictures can be checked or styled: `bar`, `errorbar`,
//! `line`, `marker`, `grid`, `axis`, `tick-label`, `group-label`, `legend-swatch`,
//! `legend-label`, `title`, `x-label`, `y-label`.

use std::fmt::Write as _;

/// A value with its spread: the mean over runs and the sample standard deviation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stat {
    pub mean: f64,
    pub sd: f64,
}

/// One group of bars (a setting): one optional value per series (`None`: no runs, no bar).
#[derive(Clone, Debug, PartialEq)]
pub struct BarGroup {
    pub label: String,
    pub values: Vec<Option<Stat>>,
}

/// A grouped bar chart: groups along x, one bar per series in every group, error bars of one
/// standard deviation.
#[derive(Clone, Debug, PartialEq)]
pub struct BarChart {
    pub title: String,
    pub y_label: String,
    /// Series names (the legend), in bar order.
    pub series: Vec<String>,
    pub groups: Vec<BarGroup>,
}

/// One line of a line chart: points `(x, value)` in x order.
#[derive(Clone, Debug, PartialEq)]
pub struct LineSeries {
    pub name: String,
    pub points: Vec<(f64, Stat)>,
}

/// A line chart with error bars at every point.
#[derive(Clone, Debug, PartialEq)]
pub struct LineChart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<LineSeries>,
}

/// The series colours, in order (Okabe-Ito, most contrasting first); they repeat after eight.
pub const PALETTE: [&str; 8] = ["#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#F0E442", "#000000"];

/// The `font-family` of every text.
pub const FONT_FAMILY: &str = "DejaVu Sans, Arial, sans-serif";

/// The colour of series `index`.
pub fn series_color(index: usize) -> &'static str {
    PALETTE[index % PALETTE.len()]
}

/// Sideways offset between neighbouring series of a line chart, in pixels.
const LINE_DODGE: f64 = 5.0;
const TITLE_SIZE: f64 = 16.0;
const LABEL_SIZE: f64 = 13.0;
const TICK_SIZE: f64 = 11.0;
const LEGEND_SIZE: f64 = 12.0;
/// The smallest figure width.
const MIN_WIDTH: f64 = 640.0;
const PLOT_HEIGHT: f64 = 300.0;
/// The smallest plot width, even when a legend on the right takes much of the figure.
const MIN_PLOT_WIDTH: f64 = 440.0;
const RIGHT_PAD: f64 = 24.0;
/// Texts longer than this are cut (with an ellipsis) where space is counted: group labels and
/// legend names. The title is never cut.
const MAX_LABEL_CHARS: usize = 48;
/// Values are clamped to this magnitude so that sums and spans stay finite.
const LIMIT: f64 = 1e300;
const TEXT_COLOR: &str = "#222222";
const MUTED_COLOR: &str = "#555555";
const GRID_COLOR: &str = "#e2e2e2";
const AXIS_COLOR: &str = "#444444";
const WHISKER_COLOR: &str = "#1a1a1a";

// ---------------------------------------------------------------------------------------------
// Bar chart.

/// A bar's value: the mean and, when it has one, the standard deviation (positive).
#[derive(Clone, Copy)]
struct BarValue {
    mean: f64,
    sd: Option<f64>,
}

fn bar_value(stat: Option<Stat>) -> Option<BarValue> {
    let stat = stat?;
    if !stat.mean.is_finite() {
        return None;
    }
    let sd = stat.sd.abs();
    Some(BarValue { mean: clamp(stat.mean), sd: (sd.is_finite() && sd > 0.0).then(|| clamp(sd)) })
}

/// How the group labels are written under the x axis.
enum GroupLabels {
    /// Horizontal, each label as one or more lines.
    Flat(Vec<Vec<String>>),
    /// Single lines rotated by 45 degrees.
    Rotated(Vec<String>),
}

/// The SVG text of a bar chart.
pub fn bar_chart_svg(chart: &BarChart) -> String {
    let series_count = chart.series.len().max(chart.groups.iter().map(|g| g.values.len()).max().unwrap_or(0));
    let names: Vec<String> = (0..series_count)
        .map(|i| chart.series.get(i).cloned().unwrap_or_else(|| format!("series {}", i + 1)))
        .collect();
    let values: Vec<Vec<Option<BarValue>>> = chart
        .groups
        .iter()
        .map(|g| (0..series_count).map(|s| bar_value(g.values.get(s).copied().flatten())).collect())
        .collect();
    let all: Vec<BarValue> = values.iter().flatten().flatten().copied().collect();
    let n = chart.groups.len();

    // The value axis: always holds 0 (the bars' base); when no mean is negative it starts at 0
    // and whiskers are clamped there.
    let non_negative = all.iter().all(|v| v.mean >= 0.0);
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    for v in &all {
        let sd = v.sd.unwrap_or(0.0);
        hi = hi.max(v.mean).max(v.mean + sd);
        lo = lo.min(v.mean);
        if !non_negative {
            lo = lo.min(v.mean - sd);
        }
    }
    if hi - lo <= 1e-300 {
        hi = lo + 1.0;
    }
    let y_axis = NiceAxis::expanded(lo, hi, 5);
    let y_tick_labels: Vec<String> = y_axis.ticks.iter().map(|&t| y_axis.label(t)).collect();
    let y_tick_width = y_tick_labels.iter().map(|l| text_width(l, TICK_SIZE)).fold(0.0, f64::max);

    // Horizontal layout of the groups and their labels.
    let slot_min = 12.0;
    let group_min = (series_count.max(1) as f64 * slot_min / 0.8).max(40.0);
    let labels: Vec<String> = chart.groups.iter().map(|g| shorten(&g.label)).collect();
    let (group_labels, group_width) = layout_group_labels(&labels, group_min);

    let y_label_band = if chart.y_label.trim().is_empty() { 10.0 } else { 32.0 };
    let mut left = y_label_band + y_tick_width + 12.0;
    let group_label_height = match &group_labels {
        GroupLabels::Flat(lines) => {
            let rows = lines.iter().map(Vec::len).max().unwrap_or(0) as f64;
            rows * (TICK_SIZE + 3.0) + 14.0
        }
        GroupLabels::Rotated(lines) => {
            // Rotated labels reach left of their group: the first ones may need a wider margin.
            for (i, l) in lines.iter().enumerate() {
                let reach = text_width(l, TICK_SIZE) * FRAC_1_SQRT_2 - (i as f64 + 0.5) * group_width + 8.0;
                left = left.max(reach);
            }
            let longest = lines.iter().map(|l| text_width(l, TICK_SIZE)).fold(0.0, f64::max);
            (longest + TICK_SIZE) * FRAC_1_SQRT_2 + 18.0
        }
    };

    let legend_items: Vec<LegendItem> = names
        .iter()
        .enumerate()
        .map(|(i, name)| LegendItem { name: shorten(name), color: series_color(i), marker: None })
        .collect();
    let content_width = n as f64 * group_width;
    let (legend, plot_width) = place_legend(&legend_items, left, content_width);

    let title_band = if chart.title.trim().is_empty() { 14.0 } else { 40.0 };
    let top = title_band + legend.top_band();
    let plot_height = PLOT_HEIGHT.max(legend.right_height() - 8.0);
    let bottom = top + plot_height;
    let width = figure_width(left + plot_width + legend.right_band() + RIGHT_PAD, &chart.title);
    let height = (bottom + group_label_height + 8.0).ceil();
    let group_width = if n > 0 { plot_width / n as f64 } else { plot_width };

    let y = Scale { d0: y_axis.lo, d1: y_axis.hi, r0: bottom, r1: top };
    let mut svg = Svg::new(width, height, &chart.title);
    svg.title(&chart.title, left, plot_width, width);
    svg.y_grid_and_ticks(&y_axis, &y_tick_labels, y, left, plot_width);
    if !chart.y_label.trim().is_empty() {
        svg.y_label(&chart.y_label, 8.0 + LABEL_SIZE * 0.8, top + plot_height / 2.0);
    }

    // Bars, then whiskers on top of them.
    let slot = ((group_width * 0.8) / series_count.max(1) as f64).min(44.0);
    let bar_width = slot * 0.88;
    let zero = y.map(0.0);
    let floor = y_axis.lo;
    let mut whiskers = String::new();
    for (g, group) in values.iter().enumerate() {
        let start = left + g as f64 * group_width + (group_width - slot * series_count as f64) / 2.0;
        for (s, value) in group.iter().enumerate() {
            let Some(v) = value else { continue };
            let x = start + s as f64 * slot + (slot - bar_width) / 2.0;
            let top_y = y.map(v.mean.max(0.0));
            let bar_height = (y.map(v.mean.min(0.0)) - top_y).abs();
            let _ = write!(
                svg.out,
                "<rect class=\"bar\" x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{}\">",
                num(x),
                num(top_y),
                num(bar_width),
                num(bar_height),
                series_color(s)
            );
            let sd_text = v.sd.map(|sd| format!(" \u{b1} {}", value_text(sd))).unwrap_or_default();
            let _ = writeln!(
                svg.out,
                "<title>{}, {}: {}{}</title></rect>",
                escape(&names[s]),
                escape(&chart.groups[g].label),
                value_text(v.mean),
                escape(&sd_text)
            );
            if let Some(sd) = v.sd {
                let cx = x + bar_width / 2.0;
                let cap = (bar_width * 0.5).min(10.0) / 2.0;
                let low = v.mean - sd;
                let clamped = non_negative && low < floor;
                let (y_low, y_high) = (y.map(if clamped { floor } else { low }), y.map(v.mean + sd));
                let mut d = format!(
                    "M{} {}V{}M{} {}H{}",
                    num(cx),
                    num(y_low),
                    num(y_high),
                    num(cx - cap),
                    num(y_high),
                    num(cx + cap)
                );
                if !clamped {
                    let _ = write!(d, "M{} {}H{}", num(cx - cap), num(y_low), num(cx + cap));
                }
                let _ = writeln!(
                    whiskers,
                    "<path class=\"errorbar\" d=\"{d}\" fill=\"none\" stroke=\"{WHISKER_COLOR}\" stroke-width=\"1.2\"/>"
                );
            }
        }
    }
    svg.out.push_str(&whiskers);

    // Axes: the left spine, the bottom line and, when the axis holds negative values, zero.
    svg.line(left, top, left, bottom, AXIS_COLOR, 1.0, "axis");
    svg.line(left, bottom, left + plot_width, bottom, AXIS_COLOR, 1.0, "axis");
    if y_axis.lo < 0.0 {
        svg.line(left, zero, left + plot_width, zero, AXIS_COLOR, 1.0, "axis");
    }
    if all.is_empty() {
        svg.no_data(left + plot_width / 2.0, top + plot_height / 2.0);
    }

    // Group labels.
    let label_top = bottom + 6.0;
    match &group_labels {
        GroupLabels::Flat(lines) => {
            for (g, group_lines) in lines.iter().enumerate() {
                let cx = left + (g as f64 + 0.5) * group_width;
                for (r, line) in group_lines.iter().enumerate() {
                    let ty = label_top + TICK_SIZE + r as f64 * (TICK_SIZE + 3.0);
                    svg.text(cx, ty, TICK_SIZE, "middle", TEXT_COLOR, "", "group-label", line);
                }
            }
        }
        GroupLabels::Rotated(lines) => {
            for (g, line) in lines.iter().enumerate() {
                let cx = left + (g as f64 + 0.5) * group_width + TICK_SIZE * 0.35;
                let ty = label_top + 4.0;
                let rotate = format!(" transform=\"rotate(-45 {} {})\"", num(cx), num(ty));
                svg.text(cx, ty, TICK_SIZE, "end", TEXT_COLOR, &rotate, "group-label", line);
            }
        }
    }

    svg.legend(&legend, &legend_items, left, plot_width, title_band, top);
    svg.finish()
}

/// Chooses how to write the group labels and the width of a group: one horizontal line when
/// all labels fit (widening the groups a little if needed), else wrapped on spaces into at most
/// three lines, else rotated.
fn layout_group_labels(labels: &[String], group_min: f64) -> (GroupLabels, f64) {
    let n = labels.len();
    if n == 0 {
        return (GroupLabels::Flat(Vec::new()), group_min);
    }
    let budget = (960.0 / n as f64).max(group_min);
    let widest = labels.iter().map(|l| text_width(l, TICK_SIZE)).fold(0.0, f64::max);
    if widest + 10.0 <= budget {
        let lines = labels.iter().map(|l| vec![l.clone()]).collect();
        return (GroupLabels::Flat(lines), group_min.max(widest + 10.0));
    }
    let wrapped: Vec<Vec<String>> = labels.iter().map(|l| wrap(l, budget - 10.0)).collect();
    let fits =
        wrapped.iter().all(|lines| lines.len() <= 3 && lines.iter().all(|l| text_width(l, TICK_SIZE) + 10.0 <= budget));
    if fits {
        let widest = wrapped.iter().flatten().map(|l| text_width(l, TICK_SIZE)).fold(0.0, f64::max);
        return (GroupLabels::Flat(wrapped), group_min.max(widest + 10.0));
    }
    (GroupLabels::Rotated(labels.to_vec()), group_min)
}

/// Splits `text` on whitespace into lines no wider than `width` (a word wider than that makes
/// a line of its own).
fn wrap(text: &str, width: f64) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut current = String::new();
    for word in text.split_whitespace() {
        if current.is_empty() {
            current.push_str(word);
        } else if text_width(&format!("{current} {word}"), TICK_SIZE) <= width {
            current.push(' ');
            current.push_str(word);
        } else {
            lines.push(std::mem::take(&mut current));
            current.push_str(word);
        }
    }
    if !current.is_empty() || lines.is_empty() {
        lines.push(current);
    }
    lines
}

// ---------------------------------------------------------------------------------------------
// Line chart.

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

// ---------------------------------------------------------------------------------------------
// Axes.

/// A linear map from data values to picture coordinates.
#[derive(Clone, Copy)]
struct Scale {
    d0: f64,
    d1: f64,
    r0: f64,
    r1: f64,
}

impl Scale {
    fn map(&self, v: f64) -> f64 {
        self.r0 + (v - self.d0) / (self.d1 - self.d0) * (self.r1 - self.r0)
    }
}

/// An axis range with its ticks at multiples of a 1-2-5 step.
#[derive(Clone, Debug, PartialEq)]
pub struct NiceAxis {
    pub lo: f64,
    pub hi: f64,
    pub step: f64,
    pub ticks: Vec<f64>,
}

impl NiceAxis {
    /// The range `lo..hi` (with `lo < hi`) widened to whole steps, with about `target` ticks.
    pub fn expanded(lo: f64, hi: f64, target: usize) -> NiceAxis {
        let step = nice_step(hi - lo, target);
        let nlo = (lo / step + 1e-9).floor() * step;
        let nhi = (hi / step - 1e-9).ceil() * step;
        let (nlo, nhi) = if nhi > nlo { (nlo, nhi) } else { (lo, hi) };
        NiceAxis { lo: nlo, hi: nhi, step, ticks: ticks_within(nlo, nhi, step) }
    }

    /// The range `lo..hi` (with `lo < hi`) with a margin of 4% on both sides, ticks inside it.
    pub fn padded(lo: f64, hi: f64, target: usize) -> NiceAxis {
        let pad = (hi - lo) * 0.04;
        let (plo, phi) = (lo - pad, hi + pad);
        let step = nice_step(hi - lo, target);
        NiceAxis { lo: plo, hi: phi, step, ticks: ticks_within(plo, phi, step) }
    }

    /// The text of tick `value`, with as many decimals as the step needs.
    pub fn label(&self, value: f64) -> String {
        let magnitude = self.lo.abs().max(self.hi.abs());
        let step_exp = self.step.log10().floor() as i32;
        if magnitude >= 1e15 || step_exp < -4 {
            if value == 0.0 {
                return "0".to_owned();
            }
            let value_exp = value.abs().log10().floor() as i32;
            let digits = (value_exp - step_exp).clamp(0, 15) as usize;
            return format!("{:.*e}", digits, value);
        }
        let decimals = (-step_exp).max(0) as usize;
        format!("{:.*}", decimals, value)
    }
}

/// A step of 1, 2 or 5 times a power of ten giving about `target` intervals over `span`.
fn nice_step(span: f64, target: usize) -> f64 {
    let raw = span / target.max(1) as f64;
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let magnitude = 10f64.powf(raw.log10().floor());
    let fraction = raw / magnitude;
    // Rounded to the nearest of 1, 2, 5, 10 (on a rough log scale), so the number of ticks
    // stays within about 0.7 to 1.5 times the target and little of the axis is wasted.
    let mantissa = if fraction < 1.5 {
        1.0
    } else if fraction < 3.0 {
        2.0
    } else if fraction < 7.0 {
        5.0
    } else {
        10.0
    };
    mantissa * magnitude
}

/// The multiples of `step` in `lo..=hi` (at most 200).
fn ticks_within(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let first = (lo / step - 1e-9).ceil();
    let last = (hi / step + 1e-9).floor();
    let count = (last - first + 1.0).clamp(0.0, 200.0) as usize;
    // `+ 0.0` turns -0 into 0.
    (0..count).map(|i| (first + i as f64) * step + 0.0).collect()
}

// ---------------------------------------------------------------------------------------------
// Legend.

struct LegendItem {
    name: String,
    color: &'static str,
    /// The marker shape of a line chart's series; `None`: a filled square (bars).
    marker: Option<usize>,
}

/// Where the legend goes: one row above the plot, or a column right of it.
enum Legend {
    None,
    Top { row_width: f64 },
    Right { width: f64, height: f64 },
}

const LEGEND_ROW: f64 = 20.0;

impl Legend {
    fn top_band(&self) -> f64 {
        if let Legend::Top { .. } = self {
            LEGEND_ROW + 10.0
        } else {
            0.0
        }
    }

    fn right_band(&self) -> f64 {
        if let Legend::Right { width, .. } = self {
            width + 16.0
        } else {
            0.0
        }
    }

    fn right_height(&self) -> f64 {
        if let Legend::Right { height, .. } = self {
            *height
        } else {
            0.0
        }
    }
}

fn swatch_width(item: &LegendItem) -> f64 {
    if item.marker.is_some() {
        24.0
    } else {
        12.0
    }
}

/// Chooses the legend's place and the plot width: the plot is at least `content_width` wide
/// and the figure at least [`MIN_WIDTH`].
fn place_legend(items: &[LegendItem], left: f64, content_width: f64) -> (Legend, f64) {
    if items.is_empty() {
        return (Legend::None, content_width.max(MIN_WIDTH - left - RIGHT_PAD));
    }
    let entry = |item: &LegendItem| swatch_width(item) + 6.0 + text_width(&item.name, LEGEND_SIZE);
    let row_width = items.iter().map(entry).sum::<f64>() + 18.0 * (items.len() - 1) as f64;
    let plot_width = content_width.max(MIN_WIDTH - left - RIGHT_PAD);
    if row_width <= plot_width {
        return (Legend::Top { row_width }, plot_width);
    }
    let width = items.iter().map(entry).fold(0.0, f64::max);
    let height = items.len() as f64 * LEGEND_ROW;
    let legend = Legend::Right { width, height };
    let plot_width = content_width.max(MIN_WIDTH - left - RIGHT_PAD - legend.right_band()).max(MIN_PLOT_WIDTH);
    (legend, plot_width)
}

// ---------------------------------------------------------------------------------------------
// SVG writing.

struct Svg {
    out: String,
}

impl Svg {
    fn new(width: f64, height: f64, title: &str) -> Svg {
        let mut out = String::new();
        let (w, h) = (num(width), num(height));
        out.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        let _ = writeln!(
            out,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">"
        );
        if !title.trim().is_empty() {
            let _ = writeln!(out, "<title>{}</title>", escape(title));
        }
        let _ =
            writeln!(out, "<rect class=\"background\" x=\"0\" y=\"0\" width=\"{w}\" height=\"{h}\" fill=\"#ffffff\"/>");
        Svg { out }
    }

    fn finish(mut self) -> String {
        self.out.push_str("</svg>\n");
        self.out
    }

    #[allow(clippy::too_many_arguments)]
    fn text(&mut self, x: f64, y: f64, size: f64, anchor: &str, fill: &str, extra: &str, class: &str, content: &str) {
        let _ = writeln!(
            self.out,
            "<text class=\"{class}\" x=\"{}\" y=\"{}\" font-family=\"{FONT_FAMILY}\" font-size=\"{}\" text-anchor=\"{anchor}\" fill=\"{fill}\"{extra}>{}</text>",
            num(x),
            num(y),
            num(size),
            escape(content)
        );
    }

    #[allow(clippy::too_many_arguments)]
    fn line(&mut self, x1: f64, y1: f64, x2: f64, y2: f64, stroke: &str, width: f64, class: &str) {
        let _ = writeln!(
            self.out,
            "<line class=\"{class}\" x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{stroke}\" stroke-width=\"{}\"/>",
            num(x1),
            num(y1),
            num(x2),
            num(y2),
            num(width)
        );
    }

    /// The title, centred over the plot when it fits there, over the figure otherwise.
    fn title(&mut self, title: &str, left: f64, plot_width: f64, width: f64) {
        if title.trim().is_empty() {
            return;
        }
        let half = text_width(title, TITLE_SIZE) / 2.0;
        let centre = left + plot_width / 2.0;
        let cx = if centre - half >= 8.0 && centre + half <= width - 8.0 { centre } else { width / 2.0 };
        self.text(cx, 26.0, TITLE_SIZE, "middle", TEXT_COLOR, " font-weight=\"bold\"", "title", title);
    }

    fn y_label(&mut self, label: &str, x: f64, y: f64) {
        let rotate = format!(" transform=\"rotate(-90 {} {})\"", num(x), num(y));
        self.text(x, y, LABEL_SIZE, "middle", TEXT_COLOR, &rotate, "y-label", label);
    }

    /// Horizontal gridlines, tick marks and tick labels of the value axis.
    fn y_grid_and_ticks(&mut self, axis: &NiceAxis, labels: &[String], y: Scale, left: f64, plot_width: f64) {
        for (&t, label) in axis.ticks.iter().zip(labels) {
            let ty = y.map(t);
            self.line(left, ty, left + plot_width, ty, GRID_COLOR, 1.0, "grid");
            self.line(left - 4.0, ty, left, ty, AXIS_COLOR, 1.0, "axis");
            self.text(left - 7.0, ty + TICK_SIZE * 0.35, TICK_SIZE, "end", TEXT_COLOR, "", "tick-label", label);
        }
    }

    fn no_data(&mut self, x: f64, y: f64) {
        self.text(x, y, LABEL_SIZE, "middle", MUTED_COLOR, "", "no-data", "no data");
    }

    /// Marker shape `shape` (circle, square, triangle, diamond, inverted triangle, pentagon,
    /// repeating) centred on `(x, y)`.
    fn marker(&mut self, shape: usize, x: f64, y: f64, color: &str) {
        let r = 4.0;
        let style = format!("fill=\"{color}\" stroke=\"#ffffff\" stroke-width=\"0.8\"");
        let polygon = |points: &[(f64, f64)]| -> String {
            let mut d = String::new();
            for (i, (px, py)) in points.iter().enumerate() {
                let _ = write!(d, "{}{} {}", if i == 0 { "M" } else { "L" }, num(x + px * r), num(y + py * r));
            }
            d.push('Z');
            d
        };
        let d = match shape % 6 {
            0 => {
                let _ = writeln!(
                    self.out,
                    "<circle class=\"marker\" cx=\"{}\" cy=\"{}\" r=\"{}\" {style}/>",
                    num(x),
                    num(y),
                    num(r)
                );
                return;
            }
            1 => polygon(&[(-0.85, -0.85), (0.85, -0.85), (0.85, 0.85), (-0.85, 0.85)]),
            2 => polygon(&[(0.0, -1.15), (1.0, 0.75), (-1.0, 0.75)]),
            3 => polygon(&[(0.0, -1.2), (1.2, 0.0), (0.0, 1.2), (-1.2, 0.0)]),
            4 => polygon(&[(0.0, 1.15), (1.0, -0.75), (-1.0, -0.75)]),
            _ => polygon(&[(0.0, -1.1), (1.05, -0.34), (0.65, 0.89), (-0.65, 0.89), (-1.05, -0.34)]),
        };
        let _ = writeln!(self.out, "<path class=\"marker\" d=\"{d}\" {style}/>");
    }

    fn legend_entry(&mut self, item: &LegendItem, x: f64, cy: f64) -> f64 {
        match item.marker {
            None => {
                let _ = writeln!(
                    self.out,
                    "<rect class=\"legend-swatch\" x=\"{}\" y=\"{}\" width=\"12\" height=\"12\" fill=\"{}\"/>",
                    num(x),
                    num(cy - 6.0),
                    item.color
                );
            }
            Some(shape) => {
                let _ = writeln!(
                    self.out,
                    "<line class=\"legend-swatch\" x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{}\" stroke-width=\"2\"/>",
                    num(x),
                    num(cy),
                    num(x + 24.0),
                    num(cy),
                    item.color
                );
                self.marker(shape, x + 12.0, cy, item.color);
            }
        }
        let text_x = x + swatch_width(item) + 6.0;
        self.text(text_x, cy + LEGEND_SIZE * 0.35, LEGEND_SIZE, "start", TEXT_COLOR, "", "legend-label", &item.name);
        text_x + text_width(&item.name, LEGEND_SIZE)
    }

    fn legend(&mut self, legend: &Legend, items: &[LegendItem], left: f64, plot_width: f64, title_band: f64, top: f64) {
        match legend {
            Legend::None => {}
            Legend::Top { row_width } => {
                let mut x = left + (plot_width - row_width) / 2.0;
                let cy = title_band + LEGEND_ROW / 2.0;
                for item in items {
                    x = self.legend_entry(item, x, cy) + 18.0;
                }
            }
            Legend::Right { .. } => {
                let x = left + plot_width + 16.0;
                for (i, item) in items.iter().enumerate() {
                    self.legend_entry(item, x, top + LEGEND_ROW / 2.0 + i as f64 * LEGEND_ROW);
                }
            }
        }
    }
}

/// The figure width: `needed`, at least [`MIN_WIDTH`] and wide enough for the title, rounded up
/// to a whole number of pixels.
fn figure_width(needed: f64, title: &str) -> f64 {
    needed.max(MIN_WIDTH).max(text_width(title, TITLE_SIZE) + 24.0).ceil()
}

// ---------------------------------------------------------------------------------------------
// Text and numbers.

const FRAC_1_SQRT_2: f64 = std::f64::consts::FRAC_1_SQRT_2;

fn clamp(v: f64) -> f64 {
    v.clamp(-LIMIT, LIMIT)
}

/// A coordinate with at most two decimals and no trailing zeros.
fn num(v: f64) -> String {
    if !v.is_finite() {
        return "0".to_owned();
    }
    let text = format!("{v:.2}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    if text == "-0" {
        "0".to_owned()
    } else {
        text.to_owned()
    }
}

/// A data value for a tooltip: up to four significant decimals, compact for huge or tiny ones.
fn value_text(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e9 || v.abs() < 1e-3) {
        return format!("{v:.3e}");
    }
    let text = format!("{v:.4}");
    text.trim_end_matches('0').trim_end_matches('.').to_owned()
}

/// `text` safe inside an XML element or a double-quoted attribute: markup characters escaped,
/// characters XML does not allow replaced by a space.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => out.push(' '),
            c if (c as u32) < 0x20 || c == '\u{fffe}' || c == '\u{ffff}' => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// `text` cut to [`MAX_LABEL_CHARS`] characters, with an ellipsis when cut.
fn shorten(text: &str) -> String {
    let text = text.trim();
    if text.chars().count() <= MAX_LABEL_CHARS {
        text.to_owned()
    } else {
        let mut cut: String = text.chars().take(MAX_LABEL_CHARS - 1).collect();
        cut.push('\u{2026}');
        cut
    }
}

/// An estimate of the width of `text` at font size `size` in DejaVu Sans (advance widths of
/// its glyph classes, slightly generous).
pub fn text_width(text: &str, size: f64) -> f64 {
    let em: f64 = text
        .chars()
        .map(|c| match c {
            'i' | 'j' | 'l' | 'I' | '|' | '!' | '\'' => 0.29,
            '.' | ',' | ':' | ';' | ' ' => 0.33,
            'f' | 't' | 'r' | '(' | ')' | '[' | ']' | '{' | '}' | '-' | '/' | '\\' => 0.40,
            's' | 'c' | 'z' | 'J' | '"' => 0.56,
            '=' | '+' | '<' | '>' | '~' | '\u{b1}' | '#' => 0.84,
            'm' | 'M' | 'W' | '%' => 0.98,
            'w' | '@' => 0.84,
            'A'..='Z' => 0.73,
            '0'..='9' => 0.64,
            c if (c as u32) < 0x80 => 0.62,
            c if (c as u32) >= 0x2e80 => 1.0,
            _ => 0.68,
        })
        .sum();
    em * size
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn stat(mean: f64, sd: f64) -> Option<Stat> {
        Some(Stat { mean, sd })
    }

    fn bars(series: &[&str], groups: Vec<(&str, Vec<Option<Stat>>)>) -> BarChart {
        BarChart {
            title: "Title".into(),
            y_label: "value".into(),
            series: series.iter().map(|s| s.to_string()).collect(),
            groups: groups.into_iter().map(|(label, values)| BarGroup { label: label.into(), values }).collect(),
        }
    }

    fn sample_bars() -> BarChart {
        let names = ["naive", "no-c3", "eps", "hpr", "oracle"];
        let groups = (0..9)
            .map(|g| {
                let values = (0..5).map(|s| stat(10.0 + g as f64 + 3.0 * s as f64, 1.0 + 0.5 * s as f64)).collect();
                (["s=0.10 c=0.20", "s=0.20 c=0.20", "s=0.40 c=0.50"][g % 3], values)
            })
            .collect();
        bars(&names, groups)
    }

    fn sample_lines() -> LineChart {
        LineChart {
            title: "Lines".into(),
            x_label: "loss".into(),
            y_label: "rate".into(),
            series: (0..3)
                .map(|s| LineSeries {
                    name: format!("method {s}"),
                    points: (0..5)
                        .map(|i| (i as f64 * 0.1, Stat { mean: 1.0 - 0.1 * i as f64 * s as f64, sd: 0.05 }))
                        .collect(),
                })
                .collect(),
        }
    }

    /// The SVG must be readable by usvg (the renderer behind `png`).
    fn assert_parses(svg: &str) {
        let options = resvg::usvg::Options::default();
        if let Err(e) = resvg::usvg::Tree::from_str(svg, &options) {
            panic!("usvg rejects the SVG: {e}\n{svg}");
        }
    }

    /// The opening tags of the elements whose tag starts with `start`.
    fn tags<'a>(svg: &'a str, start: &str) -> Vec<&'a str> {
        svg.match_indices(start).map(|(i, _)| &svg[i..i + svg[i..].find('>').unwrap()]).collect()
    }

    fn attr(tag: &str, name: &str) -> f64 {
        let key = format!(" {name}=\"");
        let start = tag.find(&key).unwrap_or_else(|| panic!("no {name} in {tag}")) + key.len();
        let end = start + tag[start..].find('"').unwrap();
        tag[start..end].parse().unwrap()
    }

    fn count(svg: &str, needle: &str) -> usize {
        svg.matches(needle).count()
    }

    #[test]
    fn bar_chart_is_standalone_svg() {
        let svg = bar_chart_svg(&sample_bars());
        assert_parses(&svg);
        assert!(svg.contains("<svg xmlns=\"http://www.w3.org/2000/svg\""));
        let root = tags(&svg, "<svg ")[0];
        let (w, h) = (attr(root, "width"), attr(root, "height"));
        assert!(root.contains(&format!("viewBox=\"0 0 {w} {h}\"")));
        assert!(w >= 640.0 && h > 0.0);
        let background = tags(&svg, "<rect class=\"background\"")[0];
        assert_eq!((attr(background, "width"), attr(background, "height")), (w, h));
        assert!(background.contains("fill=\"#ffffff\""));
        assert!(svg.contains("font-family=\"DejaVu Sans, Arial, sans-serif\""));
        for text in ["Title", "naive", "oracle", "s=0.40 c=0.50", "value"] {
            assert!(svg.contains(&format!(">{text}</text>")), "{text}");
        }
        assert!(svg.trim_end().ends_with("</svg>"));
    }

    #[test]
    fn one_bar_per_finite_value() {
        let chart = bars(
            &["a", "b", "c"],
            vec![
                ("g1", vec![stat(1.0, 0.1), None, stat(3.0, 0.2)]),
                ("g2", vec![None, None, None]),
                ("g3", vec![stat(2.0, f64::NAN), stat(f64::NAN, 1.0), stat(f64::INFINITY, 1.0)]),
                ("g4", vec![stat(0.0, 0.0), stat(5.0, 1.0)]),
            ],
        );
        let svg = bar_chart_svg(&chart);
        assert_parses(&svg);
        assert_eq!(count(&svg, "class=\"bar\""), 5);
        assert_eq!(sample_bars().groups.len() * 5, count(&bar_chart_svg(&sample_bars()), "class=\"bar\""));
    }

    #[test]
    fn bars_are_in_series_order_with_series_colours() {
        let svg = bar_chart_svg(&sample_bars());
        let tags = tags(&svg, "<rect class=\"bar\"");
        for group in tags.chunks(5) {
            for (s, pair) in group.windows(2).enumerate() {
                assert!(attr(pair[0], "x") < attr(pair[1], "x"));
                assert!(pair[0].contains(&format!("fill=\"{}\"", series_color(s))));
            }
        }
        assert_eq!(PALETTE.iter().collect::<std::collections::BTreeSet<_>>().len(), PALETTE.len());
    }

    #[test]
    fn bar_heights_are_proportional_to_values() {
        let chart =
            bars(&["a", "b"], vec![("g1", vec![stat(10.0, 1.0), stat(25.0, 2.0)]), ("g2", vec![stat(4.0, 0.0), None])]);
        let svg = bar_chart_svg(&chart);
        let tags = tags(&svg, "<rect class=\"bar\"");
        let heights: Vec<f64> = tags.iter().map(|t| attr(t, "height")).collect();
        assert!((heights[1] / heights[0] - 2.5).abs() < 1e-3, "{heights:?}");
        assert!((heights[2] / heights[0] - 0.4).abs() < 1e-3, "{heights:?}");
        // All bars stand on the same base line.
        let bases: Vec<f64> = tags.iter().map(|t| attr(t, "y") + attr(t, "height")).collect();
        assert!(bases.iter().all(|b| (b - bases[0]).abs() < 0.02), "{bases:?}");
    }

    #[test]
    fn negative_bars_hang_below_zero() {
        let chart = bars(&["a"], vec![("up", vec![stat(2.0, 0.5)]), ("down", vec![stat(-1.0, 0.5)])]);
        let svg = bar_chart_svg(&chart);
        assert_parses(&svg);
        let tags = tags(&svg, "<rect class=\"bar\"");
        let (up, down) = (tags[0], tags[1]);
        assert!((attr(up, "y") + attr(up, "height") - attr(down, "y")).abs() < 0.02);
        assert!((attr(up, "height") / attr(down, "height") - 2.0).abs() < 1e-3);
        assert!(svg.contains(">-1</text>") || svg.contains(">-1.0</text>"), "a negative tick");
    }

    /// The vertical extent `(top, bottom)` of an error bar path `M x y0 V y1 ...`.
    fn whisker_span(tag: &str) -> (f64, f64) {
        let d = &tag[tag.find(" d=\"M").unwrap() + 5..];
        let d = &d[..d.find('"').unwrap()];
        let y0: f64 = d.split(['V', 'M']).next().unwrap().split(' ').nth(1).unwrap().parse().unwrap();
        let y1: f64 = d.split('V').nth(1).unwrap().split('M').next().unwrap().parse().unwrap();
        (y0.min(y1), y0.max(y1))
    }

    #[test]
    fn error_bars_span_one_sd_and_are_clamped_at_zero() {
        let chart = bars(
            &["a", "b", "c", "d"],
            vec![("g", vec![stat(10.0, 2.0), stat(10.0, f64::NAN), stat(2.0, 5.0), stat(4.0, 0.0)])],
        );
        let svg = bar_chart_svg(&chart);
        assert_parses(&svg);
        let whiskers = tags(&svg, "<path class=\"errorbar\"");
        assert_eq!(whiskers.len(), 2, "no whisker for a NaN or zero sd");
        let bar = tags(&svg, "<rect class=\"bar\"")[0];
        let px_per_unit = attr(bar, "height") / 10.0;
        let (top, bottom) = whisker_span(whiskers[0]);
        assert!(((bottom - top) / px_per_unit - 4.0).abs() < 1e-2);
        assert!(((attr(bar, "y") - top) / px_per_unit - 2.0).abs() < 1e-2);
        // 2 - 5 < 0: the whisker stops at the base line, which is where the bars stand.
        let base = attr(bar, "y") + attr(bar, "height");
        let (top, bottom) = whisker_span(whiskers[1]);
        assert!((bottom - base).abs() < 0.02, "{bottom} vs {base}");
        assert!(((bottom - top) / px_per_unit - 7.0).abs() < 1e-2);
        // Caps: the unclamped whisker has two, the clamped one only its upper cap.
        assert_eq!(count(whiskers[0], "H"), 2);
        assert_eq!(count(whiskers[1], "H"), 1);
    }

    #[test]
    fn y_axis_has_nice_ticks_covering_the_data() {
        let chart = bars(&["a"], vec![("g", vec![stat(72.0, 3.0)]), ("h", vec![stat(13.0, 1.0)])]);
        let svg = bar_chart_svg(&chart);
        let labels: Vec<&str> = svg
            .split("class=\"tick-label\"")
            .skip(1)
            .map(|rest| {
                let rest = &rest[rest.find('>').unwrap() + 1..];
                &rest[..rest.find('<').unwrap()]
            })
            .collect();
        assert_eq!(labels, ["0", "20", "40", "60", "80"]);
        assert_eq!(count(&svg, "class=\"grid\""), 5);
    }

    #[test]
    fn nice_axes_use_1_2_5_steps() {
        for (lo, hi) in
            [(0.0, 1.0), (0.0, 72.0), (0.0, 315.0), (-3.2, 7.7), (0.0, 1e-7), (1e9, 1e9 + 13.0), (0.0, 1e300)]
        {
            for axis in [NiceAxis::expanded(lo, hi, 5), NiceAxis::padded(lo, hi, 5)] {
                let mantissa = axis.step / 10f64.powf(axis.step.log10().floor());
                assert!([1.0, 2.0, 5.0].iter().any(|m| (mantissa - m).abs() < 1e-6), "{lo} {hi}: {axis:?}");
                assert!((3..=12).contains(&axis.ticks.len()), "{lo} {hi}: {axis:?}");
                assert!(axis
                    .ticks
                    .iter()
                    .all(|t| *t >= axis.lo - axis.step * 1e-6 && *t <= axis.hi + axis.step * 1e-6));
                let labels: Vec<String> = axis.ticks.iter().map(|&t| axis.label(t)).collect();
                let unique: std::collections::BTreeSet<&String> = labels.iter().collect();
                assert_eq!(unique.len(), labels.len(), "{labels:?}");
            }
            let expanded = NiceAxis::expanded(lo, hi, 5);
            assert!(expanded.lo <= lo && expanded.hi >= hi);
        }
        assert_eq!(
            NiceAxis::expanded(0.0, 1.0, 5)
                .ticks
                .iter()
                .map(|&t| NiceAxis::expanded(0.0, 1.0, 5).label(t))
                .collect::<Vec<_>>(),
            ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]
        );
    }

    #[test]
    fn width_grows_with_the_groups() {
        let chart = |n: usize| {
            let groups = (0..n)
                .map(|g| BarGroup { label: format!("s=0.{g:02} c=0.20"), values: vec![stat(1.0, 0.1); 5] })
                .collect();
            BarChart { groups, ..sample_bars() }
        };
        let width = |n: usize| attr(tags(&bar_chart_svg(&chart(n)), "<svg ")[0], "width");
        assert!(width(1) >= 640.0);
        assert!(width(30) > width(9));
        assert!(width(30) >= 30.0 * 5.0 * 10.0, "bars stay at least 10 px wide");
        let svg = bar_chart_svg(&chart(30));
        assert_parses(&svg);
        let bar = tags(&svg, "<rect class=\"bar\"")[0];
        assert!(attr(bar, "width") >= 10.0);
    }

    #[test]
    fn long_group_labels_are_wrapped_or_rotated() {
        // Many long labels without spaces cannot be wrapped: they are rotated.
        let groups =
            (0..30).map(|g| BarGroup { label: format!("setting-number-{g:02}-long"), values: vec![stat(1.0, 0.1)] });
        let chart = BarChart { groups: groups.collect(), ..sample_bars() };
        let svg = bar_chart_svg(&chart);
        assert_parses(&svg);
        assert_eq!(count(&svg, "transform=\"rotate(-45"), 30);
        // Labels with spaces that do not fit on one line are wrapped.
        let groups = (0..30).map(|g| BarGroup { label: format!("s=0.{g:02} c=0.20"), values: vec![stat(1.0, 0.1)] });
        let chart = BarChart { groups: groups.collect(), ..sample_bars() };
        let svg = bar_chart_svg(&chart);
        assert_eq!(count(&svg, "rotate(-45"), 0);
        assert_eq!(count(&svg, "class=\"group-label\""), 60);
        // Few short labels stay on one line.
        let svg = bar_chart_svg(&sample_bars());
        assert_eq!(count(&svg, "class=\"group-label\""), 9);
    }

    #[test]
    fn legend_is_outside_the_plot() {
        for chart in [
            sample_bars(),
            bars(
                &["a very long series name that is long", "b", "c", "d", "e", "f", "g"],
                vec![("g", vec![stat(1.0, 0.1); 7])],
            ),
        ] {
            let svg = bar_chart_svg(&chart);
            let grid: Vec<f64> = tags(&svg, "<line class=\"grid\"").iter().map(|t| attr(t, "y1")).collect();
            let plot_top = grid.iter().copied().fold(f64::INFINITY, f64::min);
            let plot_bottom = grid.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let plot_right = tags(&svg, "<line class=\"grid\"").iter().map(|t| attr(t, "x2")).fold(0.0, f64::max);
            let swatches = tags(&svg, "<rect class=\"legend-swatch\"");
            assert_eq!(swatches.len(), chart.series.len());
            for s in swatches {
                let outside = attr(s, "y") + 12.0 <= plot_top || attr(s, "x") >= plot_right;
                assert!(outside && attr(s, "y") < plot_bottom, "{s}");
            }
        }
    }

    #[test]
    fn text_is_escaped() {
        let mut chart = bars(&["a<b & \"c\""], vec![("x>y & 'z'", vec![stat(1.0, 0.5)])]);
        chart.title = "<script>&amp;</script>\u{0}\u{1b}".into();
        chart.y_label = "\"quoted\"".into();
        let svg = bar_chart_svg(&chart);
        assert_parses(&svg);
        assert!(svg.contains("a&lt;b &amp; &quot;c&quot;"));
        assert!(svg.contains("x&gt;y &amp; &apos;z&apos;"));
        assert!(svg.contains("&lt;script&gt;&amp;amp;&lt;/script&gt;"));
        assert!(!svg.contains("<script>") && !svg.contains('\u{0}'));
    }

    #[test]
    fn degenerate_bar_charts_do_not_panic() {
        let big = f64::MAX;
        let charts = [
            bars(&[], vec![]),
            bars(&["a", "b"], vec![]),
            bars(&[], vec![("g", vec![])]),
            bars(&[], vec![("g", vec![stat(1.0, 1.0), stat(2.0, 1.0)])]),
            bars(&["a"], vec![("g", vec![stat(0.0, 0.0)]), ("h", vec![stat(0.0, 0.0)])]),
            bars(&["a"], vec![("g", vec![None]), ("h", vec![None])]),
            bars(&["a", "b"], vec![("g", vec![stat(f64::NAN, f64::NAN), stat(f64::NEG_INFINITY, f64::INFINITY)])]),
            bars(&["a", "b"], vec![("g", vec![stat(big, big), stat(-big, big)])]),
            bars(&["a"], vec![("g", vec![stat(1e-320, 1e-320)])]),
            bars(&["a"], vec![("g", vec![stat(1e9, 1.0)]), ("h", vec![stat(1e9 + 2.0, 1.0)])]),
            bars(&["a"], vec![("g", vec![stat(-5.0, -1.0)])]),
            bars(&["a"], vec![("", vec![stat(1.0, 0.1)])]),
            bars(&["x".repeat(500).as_str()], vec![("y".repeat(500).as_str(), vec![stat(1.0, 0.1)])]),
            BarChart { title: String::new(), y_label: String::new(), ..sample_bars() },
        ];
        for chart in &charts {
            let svg = bar_chart_svg(chart);
            assert_parses(&svg);
            assert!(!svg.contains("NaN") && !svg.contains("inf"), "{svg}");
        }
        assert_eq!(count(&bar_chart_svg(&charts[6]), "class=\"bar\""), 0);
        assert_eq!(count(&bar_chart_svg(&charts[3]), "class=\"bar\""), 2);
    }

    #[test]
    fn charts_are_deterministic() {
        assert_eq!(bar_chart_svg(&sample_bars()), bar_chart_svg(&sample_bars().clone()));
        assert_eq!(line_chart_svg(&sample_lines()), line_chart_svg(&sample_lines().clone()));
        // Numbers have two decimals at most.
        for svg in [bar_chart_svg(&sample_bars()), line_chart_svg(&sample_lines())] {
            for tag in tags(&svg, "<rect class=\"bar\"").iter().chain(tags(&svg, "<circle").iter()) {
                for value in tag.split('"').skip(1).step_by(2) {
                    if let Some((_, decimals)) = value.split_once('.') {
                        assert!(decimals.chars().take_while(char::is_ascii_digit).count() <= 2, "{tag}");
                    }
                }
            }
        }
    }

    #[test]
    fn line_chart_draws_lines_markers_and_error_bars() {
        let chart = sample_lines();
        let svg = line_chart_svg(&chart);
        assert_parses(&svg);
        assert_eq!(count(&svg, "class=\"line\""), 3);
        assert_eq!(count(&svg, "class=\"marker\""), 15 + 3, "one per point and one per legend entry");
        assert_eq!(count(&svg, "class=\"errorbar\""), 15);
        for text in ["Lines", "loss", "rate", "method 0", "method 2", "0.10</text>", "0.40</text>"] {
            assert!(svg.contains(&format!(">{text}")), "{text}");
        }
        // Series colours and distinct marker shapes.
        for s in 0..3 {
            assert!(svg.contains(&format!("stroke=\"{}\" stroke-width=\"2\" stroke-linejoin", series_color(s))));
        }
        assert!(svg.contains("<circle class=\"marker\"") && svg.contains("<path class=\"marker\""));
    }

    #[test]
    fn line_points_follow_their_values() {
        let chart = LineChart {
            series: vec![LineSeries {
                name: "s".into(),
                points: vec![
                    (2.0, Stat { mean: 3.0, sd: 0.0 }),
                    (0.0, Stat { mean: 1.0, sd: 0.0 }),
                    (1.0, Stat { mean: 2.0, sd: 0.0 }),
                ],
            }],
            ..sample_lines()
        };
        let svg = line_chart_svg(&chart);
        let line = tags(&svg, "<polyline class=\"line\"")[0];
        let points = &line[line.find("points=\"").unwrap() + 8..];
        let points: Vec<(f64, f64)> = points[..points.find('"').unwrap()]
            .split(' ')
            .map(|p| {
                let (x, y) = p.split_once(',').unwrap();
                (x.parse().unwrap(), y.parse().unwrap())
            })
            .collect();
        assert_eq!(points.len(), 3);
        // Sorted by x, equally spaced in both directions (the values are collinear), y going up.
        assert!(points[0].0 < points[1].0 && points[1].0 < points[2].0);
        assert!(points[0].1 > points[1].1 && points[1].1 > points[2].1);
        assert!(((points[1].0 - points[0].0) - (points[2].0 - points[1].0)).abs() < 0.02);
        assert!(((points[0].1 - points[1].1) - (points[1].1 - points[2].1)).abs() < 0.02);
        assert_eq!(count(&svg, "class=\"errorbar\""), 0);
    }

    #[test]
    fn missing_points_break_the_line() {
        let point = |x: f64, mean: f64| (x, Stat { mean, sd: 0.1 });
        let chart = LineChart {
            series: vec![LineSeries {
                name: "s".into(),
                points: vec![
                    point(0.0, 1.0),
                    point(1.0, 2.0),
                    point(2.0, f64::NAN),
                    point(3.0, 1.5),
                    point(4.0, 1.0),
                    point(f64::NAN, 1.0),
                ],
            }],
            ..sample_lines()
        };
        let svg = line_chart_svg(&chart);
        assert_parses(&svg);
        assert_eq!(count(&svg, "class=\"line\""), 2);
        assert_eq!(count(&svg, "<circle class=\"marker\""), 4 + 1);
    }

    #[test]
    fn degenerate_line_charts_do_not_panic() {
        let series = |points: Vec<(f64, Stat)>| LineSeries { name: "s".into(), points };
        let s = |mean: f64, sd: f64| Stat { mean, sd };
        let charts = [
            LineChart { series: vec![], ..sample_lines() },
            LineChart { series: vec![series(vec![])], ..sample_lines() },
            LineChart { series: vec![series(vec![(1.0, s(2.0, 0.5))])], ..sample_lines() },
            LineChart { series: vec![series(vec![(0.0, s(0.0, 0.0)), (0.0, s(0.0, 0.0))])], ..sample_lines() },
            LineChart {
                series: vec![series(vec![(f64::NAN, s(f64::NAN, f64::NAN)), (f64::INFINITY, s(1.0, 1.0))])],
                ..sample_lines()
            },
            LineChart {
                series: vec![series(vec![(-f64::MAX, s(f64::MAX, f64::MAX)), (f64::MAX, s(-f64::MAX, 1.0))])],
                ..sample_lines()
            },
            LineChart {
                series: vec![series(vec![(1e-300, s(1e-300, 0.0)), (2e-300, s(3e-300, 0.0))])],
                ..sample_lines()
            },
            LineChart { title: String::new(), x_label: String::new(), y_label: String::new(), ..sample_lines() },
            LineChart {
                series: (0..20).map(|i| series(vec![(i as f64, s(i as f64, 1.0))])).collect(),
                ..sample_lines()
            },
        ];
        for chart in &charts {
            let svg = line_chart_svg(chart);
            assert_parses(&svg);
            assert!(!svg.contains("NaN") && !svg.contains("inf"), "{svg}");
        }
    }

    fn any_f64() -> impl Strategy<Value = f64> {
        prop_oneof![
            4 => -1e6f64..1e6,
            1 => Just(0.0),
            1 => Just(f64::NAN),
            1 => Just(f64::INFINITY),
            1 => Just(f64::NEG_INFINITY),
            1 => any::<f64>(),
        ]
    }

    fn any_stat() -> impl Strategy<Value = Option<Stat>> {
        proptest::option::of((any_f64(), any_f64()).prop_map(|(mean, sd)| Stat { mean, sd }))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn any_bar_chart_gives_valid_svg(
            series in proptest::collection::vec("[a-z<&>\" ]{0,12}", 0..6),
            groups in proptest::collection::vec(("[ -~]{0,20}", proptest::collection::vec(any_stat(), 0..7)), 0..12),
        ) {
            let chart = BarChart {
                title: "t".into(),
                y_label: "y".into(),
                series,
                groups: groups.into_iter().map(|(label, values)| BarGroup { label, values }).collect(),
            };
            let svg = bar_chart_svg(&chart);
            assert_parses(&svg);
            let finite = chart.groups.iter().flat_map(|g| g.values.iter()).flatten().filter(|v| v.mean.is_finite()).count();
            prop_assert_eq!(count(&svg, "class=\"bar\""), finite);
            prop_assert_eq!(svg, bar_chart_svg(&chart));
        }

        #[test]
        fn any_line_chart_gives_valid_svg(
            series in proptest::collection::vec(("[a-z ]{0,12}", proptest::collection::vec((any_f64(), any_f64(), any_f64()), 0..8)), 0..5),
        ) {
            let chart = LineChart {
                title: "t".into(),
                x_label: "x".into(),
                y_label: "y".into(),
                series: series
                    .into_iter()
                    .map(|(name, points)| LineSeries {
                        name,
                        points: points.into_iter().map(|(x, mean, sd)| (x, Stat { mean, sd })).collect(),
                    })
                    .collect(),
            };
            let svg = line_chart_svg(&chart);
            assert_parses(&svg);
            prop_assert_eq!(svg, line_chart_svg(&chart));
        }
    }
}
