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
//!
//! Each chart is drawn in its own file, [`bar_chart_svg`] in `bar.rs` and [`line_chart_svg`] in
//! `line.rs`; this file holds their data types and what they share (the bands of the layout,
//! the axes, the legend, the SVG writer, text widths and number formats); the tests are in
//! `tests.rs`.

mod bar;
mod line;
#[cfg(test)]
mod tests;

use std::fmt::Write as _;

pub use bar::bar_chart_svg;
pub use line::line_chart_svg;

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

/// The tick labels of `axis`, and the width of the widest.
fn tick_labels(axis: &NiceAxis) -> (Vec<String>, f64) {
    let labels: Vec<String> = axis.ticks.iter().map(|&t| axis.label(t)).collect();
    let width = labels.iter().map(|l| text_width(l, TICK_SIZE)).fold(0.0, f64::max);
    (labels, width)
}

/// The plot's left edge: the band of the y label (narrow without one), the tick labels
/// (`tick_width`) and a gap.
fn left_margin(y_label: &str, tick_width: f64) -> f64 {
    let y_label_band = if y_label.trim().is_empty() { 10.0 } else { 32.0 };
    y_label_band + tick_width + 12.0
}

/// The bands of a chart from the top: the title's, a legend above the plot, the plot (taller
/// than [`PLOT_HEIGHT`] when a legend on its right needs it).
#[derive(Clone, Copy)]
struct Bands {
    title_band: f64,
    top: f64,
    plot_height: f64,
    bottom: f64,
}

impl Bands {
    fn new(title: &str, legend: &Legend) -> Bands {
        let title_band = if title.trim().is_empty() { 14.0 } else { 40.0 };
        let top = title_band + legend.top_band();
        let plot_height = PLOT_HEIGHT.max(legend.right_height() - 8.0);
        Bands { title_band, top, plot_height, bottom: top + plot_height }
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
