//! Grouped bar charts: groups along x, one bar per series in every group, error bars of one
//! standard deviation on top of the bars, group labels flat, wrapped or rotated.

use std::fmt::Write as _;

use super::{
    clamp, escape, figure_width, left_margin, num, place_legend, series_color, shorten, text_width, tick_labels,
    value_text, Bands, BarChart, Legend, LegendItem, NiceAxis, Scale, Stat, Svg, AXIS_COLOR, FRAC_1_SQRT_2, LABEL_SIZE,
    RIGHT_PAD, TEXT_COLOR, TICK_SIZE, WHISKER_COLOR,
};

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

/// A bar chart's data made drawable: one value per series in every group.
struct Bars {
    series_count: usize,
    /// The legend's names (`series N` for a series without one).
    names: Vec<String>,
    /// Per group, per series; `None`: no bar.
    values: Vec<Vec<Option<BarValue>>>,
    /// Every value that has a bar.
    all: Vec<BarValue>,
}

impl Bars {
    /// The series are as many as the longest of the names and the groups' values.
    fn new(chart: &BarChart) -> Bars {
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
        Bars { series_count, names, values, all }
    }
}

/// The value axis, and whether no mean is negative: the axis always holds 0 (the bars' base);
/// when no mean is negative it starts at 0 and whiskers are clamped there.
fn value_axis(all: &[BarValue]) -> (NiceAxis, bool) {
    let non_negative = all.iter().all(|v| v.mean >= 0.0);
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    for v in all {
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
    (NiceAxis::expanded(lo, hi, 5), non_negative)
}

/// Where everything of a bar chart goes.
struct BarLayout {
    y_axis: NiceAxis,
    y_tick_labels: Vec<String>,
    group_labels: GroupLabels,
    legend_items: Vec<LegendItem>,
    legend: Legend,
    left: f64,
    plot_width: f64,
    bands: Bands,
    width: f64,
    height: f64,
    /// The width of one group in the plot.
    group_width: f64,
}

impl BarLayout {
    /// The groups as wide as their bars and labels need, the margins as wide as the tick
    /// labels, group labels and legend need, the figure at least [`MIN_WIDTH`](super::MIN_WIDTH) wide.
    fn new(chart: &BarChart, bars: &Bars, y_axis: NiceAxis) -> BarLayout {
        let (y_tick_labels, y_tick_width) = tick_labels(&y_axis);
        let slot_min = 12.0;
        let group_min = (bars.series_count.max(1) as f64 * slot_min / 0.8).max(40.0);
        let labels: Vec<String> = chart.groups.iter().map(|g| shorten(&g.label)).collect();
        let (group_labels, group_width) = layout_group_labels(&labels, group_min);
        let left = left_margin(&chart.y_label, y_tick_width);
        let (group_label_height, left) = group_label_band(&group_labels, group_width, left);
        let legend_items: Vec<LegendItem> = bars
            .names
            .iter()
            .enumerate()
            .map(|(i, name)| LegendItem { name: shorten(name), color: series_color(i), marker: None })
            .collect();
        let n = chart.groups.len();
        let content_width = n as f64 * group_width;
        let (legend, plot_width) = place_legend(&legend_items, left, content_width);
        let bands = Bands::new(&chart.title, &legend);
        let width = figure_width(left + plot_width + legend.right_band() + RIGHT_PAD, &chart.title);
        let height = (bands.bottom + group_label_height + 8.0).ceil();
        let group_width = if n > 0 { plot_width / n as f64 } else { plot_width };
        BarLayout {
            y_axis,
            y_tick_labels,
            group_labels,
            legend_items,
            legend,
            left,
            plot_width,
            bands,
            width,
            height,
            group_width,
        }
    }
}

/// The height of the group labels' band under the plot, and the left margin widened where
/// rotated labels reach left of their group.
fn group_label_band(group_labels: &GroupLabels, group_width: f64, left: f64) -> (f64, f64) {
    match group_labels {
        GroupLabels::Flat(lines) => {
            let rows = lines.iter().map(Vec::len).max().unwrap_or(0) as f64;
            (rows * (TICK_SIZE + 3.0) + 14.0, left)
        }
        GroupLabels::Rotated(lines) => {
            // Rotated labels reach left of their group: the first ones may need a wider margin.
            let mut left = left;
            for (i, l) in lines.iter().enumerate() {
                let reach = text_width(l, TICK_SIZE) * FRAC_1_SQRT_2 - (i as f64 + 0.5) * group_width + 8.0;
                left = left.max(reach);
            }
            let longest = lines.iter().map(|l| text_width(l, TICK_SIZE)).fold(0.0, f64::max);
            ((longest + TICK_SIZE) * FRAC_1_SQRT_2 + 18.0, left)
        }
    }
}

/// The SVG text of a bar chart.
pub fn bar_chart_svg(chart: &BarChart) -> String {
    let bars = Bars::new(chart);
    let (y_axis, non_negative) = value_axis(&bars.all);
    let layout = BarLayout::new(chart, &bars, y_axis);
    let (left, plot_width) = (layout.left, layout.plot_width);
    let Bands { title_band, top, plot_height, bottom } = layout.bands;
    let y = Scale { d0: layout.y_axis.lo, d1: layout.y_axis.hi, r0: bottom, r1: top };
    let mut svg = Svg::new(layout.width, layout.height, &chart.title);
    svg.title(&chart.title, left, plot_width, layout.width);
    svg.y_grid_and_ticks(&layout.y_axis, &layout.y_tick_labels, y, left, plot_width);
    if !chart.y_label.trim().is_empty() {
        svg.y_label(&chart.y_label, 8.0 + LABEL_SIZE * 0.8, top + plot_height / 2.0);
    }
    draw_bars(&mut svg, chart, &bars, &layout, y, non_negative);

    // Axes: the left spine, the bottom line and, when the axis holds negative values, zero.
    svg.line(left, top, left, bottom, AXIS_COLOR, 1.0, "axis");
    svg.line(left, bottom, left + plot_width, bottom, AXIS_COLOR, 1.0, "axis");
    if layout.y_axis.lo < 0.0 {
        let zero = y.map(0.0);
        svg.line(left, zero, left + plot_width, zero, AXIS_COLOR, 1.0, "axis");
    }
    if bars.all.is_empty() {
        svg.no_data(left + plot_width / 2.0, top + plot_height / 2.0);
    }
    draw_group_labels(&mut svg, &layout.group_labels, left, layout.group_width, bottom);
    svg.legend(&layout.legend, &layout.legend_items, left, plot_width, title_band, top);
    svg.finish()
}

/// The bars, group by group and series by series, each with its tooltip, then all their
/// error bars (on top of every bar).
fn draw_bars(svg: &mut Svg, chart: &BarChart, bars: &Bars, layout: &BarLayout, y: Scale, non_negative: bool) {
    let (series_count, group_width) = (bars.series_count, layout.group_width);
    let slot = ((group_width * 0.8) / series_count.max(1) as f64).min(44.0);
    let bar_width = slot * 0.88;
    let floor = non_negative.then_some(layout.y_axis.lo);
    let mut whiskers = String::new();
    for (g, group) in bars.values.iter().enumerate() {
        let start = layout.left + g as f64 * group_width + (group_width - slot * series_count as f64) / 2.0;
        for (s, value) in group.iter().enumerate() {
            let Some(v) = value else { continue };
            let x = start + s as f64 * slot + (slot - bar_width) / 2.0;
            draw_bar(svg, x, bar_width, y, v, s, (&bars.names[s], &chart.groups[g].label));
            if let Some(sd) = v.sd {
                let (cx, cap) = (x + bar_width / 2.0, (bar_width * 0.5).min(10.0) / 2.0);
                let d = whisker_path(cx, cap, v.mean, sd, y, floor);
                let _ = writeln!(
                    whiskers,
                    "<path class=\"errorbar\" d=\"{d}\" fill=\"none\" stroke=\"{WHISKER_COLOR}\" stroke-width=\"1.2\"/>"
                );
            }
        }
    }
    svg.out.push_str(&whiskers);
}

/// The bar of series `s` at `x`, `width` wide, from 0 to the mean, with the tooltip
/// `series, group: mean ± sd` (`label` is the series name and the group label).
fn draw_bar(svg: &mut Svg, x: f64, width: f64, y: Scale, v: &BarValue, s: usize, label: (&str, &str)) {
    let top_y = y.map(v.mean.max(0.0));
    let bar_height = (y.map(v.mean.min(0.0)) - top_y).abs();
    let _ = write!(
        svg.out,
        "<rect class=\"bar\" x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{}\">",
        num(x),
        num(top_y),
        num(width),
        num(bar_height),
        series_color(s)
    );
    let sd_text = v.sd.map(|sd| format!(" \u{b1} {}", value_text(sd))).unwrap_or_default();
    let _ = writeln!(
        svg.out,
        "<title>{}, {}: {}{}</title></rect>",
        escape(label.0),
        escape(label.1),
        value_text(v.mean),
        escape(&sd_text)
    );
}

/// The path of an error bar at `cx` from `mean - sd` to `mean + sd` with caps `cap` to each
/// side; when it reaches below `floor` it stops there, without the lower cap.
fn whisker_path(cx: f64, cap: f64, mean: f64, sd: f64, y: Scale, floor: Option<f64>) -> String {
    let low = mean - sd;
    let clamped_at = floor.filter(|&floor| low < floor);
    let (y_low, y_high) = (y.map(clamped_at.unwrap_or(low)), y.map(mean + sd));
    let mut d =
        format!("M{} {}V{}M{} {}H{}", num(cx), num(y_low), num(y_high), num(cx - cap), num(y_high), num(cx + cap));
    if clamped_at.is_none() {
        let _ = write!(d, "M{} {}H{}", num(cx - cap), num(y_low), num(cx + cap));
    }
    d
}

/// The group labels under the plot (whose bottom is at `bottom`), centred on their groups.
fn draw_group_labels(svg: &mut Svg, group_labels: &GroupLabels, left: f64, group_width: f64, bottom: f64) {
    let label_top = bottom + 6.0;
    match group_labels {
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
