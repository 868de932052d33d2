//! SVG charts for experiment results.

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

/// The SVG text of a bar chart.
pub fn bar_chart_svg(chart: &BarChart) -> String {
    let _ = chart;
    todo!("implemented in chart.rs")
}

/// The SVG text of a line chart.
pub fn line_chart_svg(chart: &LineChart) -> String {
    let _ = chart;
    todo!("implemented in chart.rs")
}
