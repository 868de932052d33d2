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
    for (lo, hi) in [(0.0, 1.0), (0.0, 72.0), (0.0, 315.0), (-3.2, 7.7), (0.0, 1e-7), (1e9, 1e9 + 13.0), (0.0, 1e300)] {
        for axis in [NiceAxis::expanded(lo, hi, 5), NiceAxis::padded(lo, hi, 5)] {
            let mantissa = axis.step / 10f64.powf(axis.step.log10().floor());
            assert!([1.0, 2.0, 5.0].iter().any(|m| (mantissa - m).abs() < 1e-6), "{lo} {hi}: {axis:?}");
            assert!((3..=12).contains(&axis.ticks.len()), "{lo} {hi}: {axis:?}");
            assert!(axis.ticks.iter().all(|t| *t >= axis.lo - axis.step * 1e-6 && *t <= axis.hi + axis.step * 1e-6));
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
        let groups =
            (0..n).map(|g| BarGroup { label: format!("s=0.{g:02} c=0.20"), values: vec![stat(1.0, 0.1); 5] }).collect();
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
        LineChart { series: vec![series(vec![(1e-300, s(1e-300, 0.0)), (2e-300, s(3e-300, 0.0))])], ..sample_lines() },
        LineChart { title: String::new(), x_label: String::new(), y_label: String::new(), ..sample_lines() },
        LineChart { series: (0..20).map(|i| series(vec![(i as f64, s(i as f64, 1.0))])).collect(), ..sample_lines() },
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
