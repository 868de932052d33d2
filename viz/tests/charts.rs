//! Charts end to end: SVG text to PNG, and sample pictures to look at.

use viz::chart::{bar_chart_svg, line_chart_svg, BarChart, BarGroup, LineChart, LineSeries, Stat};
use viz::png::{svg_to_pixmap, svg_to_png};

const METHODS: [&str; 5] = ["naive", "no-c3", "eps", "hpr", "oracle"];

/// A sweep like the experiments make: 9 settings (3 speeds x 3 costs), 5 methods.
fn sample_bar_chart() -> BarChart {
    let mut groups = Vec::new();
    for (i, s) in [0.1, 0.2, 0.4].iter().enumerate() {
        for (j, c) in [0.1, 0.2, 0.5].iter().enumerate() {
            let base = 40.0 + 12.0 * i as f64 - 8.0 * j as f64;
            let values = (0..METHODS.len())
                .map(|m| {
                    if i == 2 && j == 2 && m == 1 {
                        None
                    } else {
                        Some(Stat { mean: base * (0.55 + 0.12 * m as f64), sd: 2.0 + m as f64 + j as f64 })
                    }
                })
                .collect();
            groups.push(BarGroup { label: format!("s={s:.2} c={c:.2}"), values });
        }
    }
    BarChart {
        title: "Delivered items per run".into(),
        y_label: "items delivered".into(),
        series: METHODS.iter().map(|s| s.to_string()).collect(),
        groups,
    }
}

fn sample_line_chart() -> LineChart {
    let series = METHODS
        .iter()
        .enumerate()
        .map(|(m, name)| LineSeries {
            name: name.to_string(),
            points: [0.0, 0.05, 0.1, 0.2, 0.3, 0.5]
                .iter()
                .map(|&p| {
                    let mean = (0.95 - p * (1.6 - 0.25 * m as f64)).max(0.02);
                    (p, Stat { mean, sd: 0.02 + 0.1 * p })
                })
                .collect(),
        })
        .collect();
    LineChart {
        title: "Success rate under message loss".into(),
        x_label: "message loss probability".into(),
        y_label: "success rate".into(),
        series,
    }
}

#[test]
fn sample_charts_rasterise() {
    for svg in [bar_chart_svg(&sample_bar_chart()), line_chart_svg(&sample_line_chart())] {
        let png = svg_to_png(&svg, 2.0).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let pixmap = svg_to_pixmap(&svg, 1.0).unwrap();
        // A white figure with coloured bars or lines and dark text.
        let coloured = pixmap.pixels().iter().filter(|p| p.red() != p.green() || p.green() != p.blue()).count();
        assert!(coloured > 1000, "{coloured} coloured pixels");
    }
}

/// Writes the sample charts as SVG and PNG under `$VIZ_SAMPLES` (default `/tmp/viz-samples`):
/// `cargo test -p viz --test charts -- --ignored`.
#[test]
#[ignore = "writes files to look at"]
fn write_samples() {
    let dir = std::env::var("VIZ_SAMPLES").unwrap_or_else(|_| "/tmp/viz-samples".into());
    std::fs::create_dir_all(&dir).unwrap();
    let many = BarChart {
        title: "Thirty settings".into(),
        y_label: "steps to finish".into(),
        series: METHODS.iter().map(|s| s.to_string()).collect(),
        groups: (0..30)
            .map(|g| BarGroup {
                label: format!("s={:.2} c={:.2}", 0.1 * (g / 6) as f64, 0.1 * (g % 6) as f64),
                values: (0..5)
                    .map(|m| Some(Stat { mean: 100.0 + 7.0 * g as f64 - 9.0 * m as f64, sd: 12.0 }))
                    .collect(),
            })
            .collect(),
    };
    let rotated = BarChart {
        title: "Long labels & many series".into(),
        y_label: "difference to naive (%)".into(),
        series: (0..7).map(|s| format!("variant with a long name {s}")).collect(),
        groups: (0..16)
            .map(|g| BarGroup {
                label: format!("scenario-{g:02}-warehouse"),
                values: (0..7)
                    .map(|m| (g + m != 9).then_some(Stat { mean: 10.0 - 3.0 * m as f64 + g as f64 * 0.5, sd: 2.5 }))
                    .collect(),
            })
            .collect(),
    };
    let empty = BarChart { title: "Nothing yet".into(), y_label: "items".into(), series: vec![], groups: vec![] };
    let zeros = BarChart {
        title: "All zero".into(),
        y_label: String::new(),
        series: vec!["a".into(), "b".into()],
        groups: vec![BarGroup { label: "g".into(), values: vec![Some(Stat { mean: 0.0, sd: 0.0 }), None] }],
    };
    let empty_lines = LineChart { title: "No lines".into(), x_label: "x".into(), y_label: "y".into(), series: vec![] };
    let side = BarChart {
        title: "Legend on the side".into(),
        y_label: "share".into(),
        series: (0..9).map(|s| format!("method number {s}")).collect(),
        groups: (0..3)
            .map(|g| BarGroup {
                label: format!("g{g}"),
                values: (0..9)
                    .map(|m| Some(Stat { mean: 0.2 + 0.07 * m as f64 + 0.05 * g as f64, sd: 0.05 }))
                    .collect(),
            })
            .collect(),
    };
    let mut side_lines = sample_line_chart();
    side_lines.title = "Lines with a side legend and negative values".into();
    for (i, s) in side_lines.series.iter_mut().enumerate() {
        s.name = format!("{} (a longer description)", s.name);
        for p in &mut s.points {
            p.1.mean -= 0.3 + 0.05 * i as f64;
        }
    }
    let charts = [
        ("bars-side", bar_chart_svg(&side)),
        ("lines-side", line_chart_svg(&side_lines)),
        ("bars", bar_chart_svg(&sample_bar_chart())),
        ("lines", line_chart_svg(&sample_line_chart())),
        ("bars-many", bar_chart_svg(&many)),
        ("bars-rotated", bar_chart_svg(&rotated)),
        ("bars-empty", bar_chart_svg(&empty)),
        ("bars-zeros", bar_chart_svg(&zeros)),
        ("lines-empty", line_chart_svg(&empty_lines)),
    ];
    for (name, svg) in charts {
        std::fs::write(format!("{dir}/{name}.svg"), &svg).unwrap();
        std::fs::write(format!("{dir}/{name}.png"), svg_to_png(&svg, 2.0).unwrap()).unwrap();
    }
}
