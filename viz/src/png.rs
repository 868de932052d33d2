//! SVG to PNG.
//!
//! Text is drawn with the DejaVu Sans font embedded in this crate, and only with it: no system
//! font is ever loaded, so the same SVG gives the same PNG bytes on every machine. Every
//! `font-family` (named or generic) that is not DejaVu Sans falls back to it.

use resvg::tiny_skia;
use resvg::usvg;
use std::sync::{Arc, OnceLock};

/// Why an SVG could not be rasterised.
#[derive(Debug, thiserror::Error)]
pub enum PngError {
    #[error("the SVG could not be read: {0}")]
    Parse(String),
    #[error("the picture is empty or too large to rasterise ({0} x {1} pixels)")]
    Size(u32, u32),
    #[error("PNG encoding failed: {0}")]
    Encode(String),
}

/// The largest width or height, in pixels, of a rasterised picture.
pub const MAX_SIDE: u32 = 16384;

/// The family name of the embedded font.
pub const FONT_FAMILY: &str = "DejaVu Sans";

/// The embedded font (DejaVu Sans, see `assets/DejaVuSans-LICENSE.txt`).
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// The font database holding only the embedded font, built once.
fn font_database() -> Arc<usvg::fontdb::Database> {
    static DATABASE: OnceLock<Arc<usvg::fontdb::Database>> = OnceLock::new();
    DATABASE
        .get_or_init(|| {
            let mut db = usvg::fontdb::Database::new();
            db.load_font_data(FONT.to_vec());
            db.set_serif_family(FONT_FAMILY);
            db.set_sans_serif_family(FONT_FAMILY);
            db.set_monospace_family(FONT_FAMILY);
            db.set_cursive_family(FONT_FAMILY);
            db.set_fantasy_family(FONT_FAMILY);
            Arc::new(db)
        })
        .clone()
}

/// The usvg options used for every conversion: embedded font only, no resource directory.
fn options() -> usvg::Options<'static> {
    usvg::Options { font_family: FONT_FAMILY.to_owned(), fontdb: font_database(), ..usvg::Options::default() }
}

/// The pixel size of a picture of `width` x `height` SVG units drawn at `scale`, or
/// [`PngError::Size`] when it is empty or larger than [`MAX_SIDE`].
fn pixel_size(width: f32, height: f32, scale: f32) -> Result<(u32, u32), PngError> {
    let side = |units: f32| -> f64 {
        let pixels = (f64::from(units) * f64::from(scale)).ceil();
        if pixels.is_nan() {
            0.0
        } else {
            pixels
        }
    };
    let (w, h) = (side(width), side(height));
    // `as u32` saturates, which is what the error message wants for huge or negative sizes.
    let (wu, hu) = (w as u32, h as u32);
    let limit = f64::from(MAX_SIDE);
    if !(scale.is_finite() && scale > 0.0) || w < 1.0 || h < 1.0 || w > limit || h > limit {
        return Err(PngError::Size(wu, hu));
    }
    Ok((wu, hu))
}

/// Rasterises `svg` at `scale` into a pixmap (premultiplied RGBA; transparent where the SVG
/// draws nothing).
pub fn svg_to_pixmap(svg: &str, scale: f32) -> Result<tiny_skia::Pixmap, PngError> {
    let tree = usvg::Tree::from_str(svg, &options()).map_err(|e| PngError::Parse(e.to_string()))?;
    let size = tree.size();
    let (width, height) = pixel_size(size.width(), size.height(), scale)?;
    let mut pixmap = tiny_skia::Pixmap::new(width, height).ok_or(PngError::Size(width, height))?;
    resvg::render(&tree, tiny_skia::Transform::from_scale(scale, scale), &mut pixmap.as_mut());
    Ok(pixmap)
}

/// Rasterises `svg` at `scale` (1.0: one pixel per SVG unit) and encodes it as PNG.
pub fn svg_to_png(svg: &str, scale: f32) -> Result<Vec<u8>, PngError> {
    let pixmap = svg_to_pixmap(svg, scale)?;
    pixmap.encode_png().map_err(|e| PngError::Encode(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chart::{bar_chart_svg, BarChart, BarGroup, Stat};

    const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

    fn sample_chart() -> BarChart {
        BarChart {
            title: "Delivered items".into(),
            y_label: "items".into(),
            series: vec!["naive".into(), "hpr".into()],
            groups: (0..3)
                .map(|g| BarGroup {
                    label: format!("g{g}"),
                    values: vec![
                        Some(Stat { mean: 1.0 + g as f64, sd: 0.5 }),
                        Some(Stat { mean: 2.0 + g as f64, sd: 0.25 }),
                    ],
                })
                .collect(),
        }
    }

    /// The width and height of a PNG, from its IHDR chunk.
    fn png_size(png: &[u8]) -> (u32, u32) {
        assert_eq!(&png[12..16], b"IHDR");
        let w = u32::from_be_bytes(png[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(png[20..24].try_into().unwrap());
        (w, h)
    }

    /// The SVG `width` attribute of the root element.
    fn svg_width(svg: &str) -> f32 {
        let start = svg.find(" width=\"").unwrap() + 8;
        let end = start + svg[start..].find('"').unwrap();
        svg[start..end].parse().unwrap()
    }

    fn dark_pixels(pixmap: &tiny_skia::Pixmap) -> usize {
        pixmap.pixels().iter().filter(|p| p.alpha() > 200 && p.red() < 80 && p.green() < 80 && p.blue() < 80).count()
    }

    fn text_svg(text: &str, family: &str) -> String {
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"200\" height=\"80\" viewBox=\"0 0 200 80\">\
             <rect width=\"200\" height=\"80\" fill=\"#ffffff\"/>\
             <text x=\"10\" y=\"60\" font-size=\"48\" font-family=\"{family}\" fill=\"#000000\">{text}</text></svg>"
        )
    }

    #[test]
    fn chart_png_has_signature_and_scaled_width() {
        let svg = bar_chart_svg(&sample_chart());
        let width = svg_width(&svg);
        for scale in [1.0f32, 2.0] {
            let png = svg_to_png(&svg, scale).unwrap();
            assert_eq!(png[..8], PNG_SIGNATURE);
            let (w, h) = png_size(&png);
            assert_eq!(w, (width * scale).ceil() as u32);
            assert!(h > 0);
        }
    }

    #[test]
    fn garbage_is_a_parse_error() {
        for garbage in ["", "this is not an svg", "<svg", "<html><body/></html>", "\u{0}\u{1}"] {
            match svg_to_png(garbage, 1.0) {
                Err(PngError::Parse(_)) => {}
                other => panic!("{garbage:?}: expected a parse error, got {other:?}"),
            }
        }
    }

    #[test]
    fn zero_and_huge_sizes_are_rejected() {
        let svg = |w: u32, h: u32| {
            format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\"/>")
        };
        assert!(matches!(svg_to_png(&svg(100, 100), 0.0), Err(PngError::Size(0, 0))));
        assert!(matches!(svg_to_png(&svg(100, 100), -1.0), Err(PngError::Size(..))));
        assert!(matches!(svg_to_png(&svg(100, 100), f32::NAN), Err(PngError::Size(..))));
        assert!(matches!(svg_to_png(&svg(100, 100), f32::INFINITY), Err(PngError::Size(..))));
        assert!(matches!(svg_to_png(&svg(20000, 10), 1.0), Err(PngError::Size(20000, 10))));
        assert!(matches!(svg_to_png(&svg(10000, 10), 2.0), Err(PngError::Size(20000, 20))));
        assert_eq!(png_size(&svg_to_png(&svg(100, 100), 0.001).unwrap()), (1, 1));
        assert_eq!(png_size(&svg_to_png(&svg(16384, 1), 1.0).unwrap()), (16384, 1));
    }

    #[test]
    fn text_is_rendered_with_the_embedded_font() {
        let blank = svg_to_pixmap(&text_svg("", "DejaVu Sans"), 1.0).unwrap();
        assert_eq!(dark_pixels(&blank), 0);
        let text = svg_to_pixmap(&text_svg("Hpr", "DejaVu Sans"), 1.0).unwrap();
        assert!(dark_pixels(&text) > 200, "only {} dark pixels", dark_pixels(&text));
        // Unknown and generic families fall back to the embedded font, with the same glyphs.
        for family in ["No Such Font", "serif", "monospace", "Arial, sans-serif"] {
            let other = svg_to_pixmap(&text_svg("Hpr", family), 1.0).unwrap();
            assert_eq!(other.data(), text.data(), "{family}");
        }
        // Chart text is drawn too: a chart with labels has more dark pixels than without.
        let mut chart = sample_chart();
        let with_text = svg_to_pixmap(&bar_chart_svg(&chart), 1.0).unwrap();
        chart.title = "A much longer title with many more letters in it".into();
        let longer = svg_to_pixmap(&bar_chart_svg(&chart), 1.0).unwrap();
        assert!(dark_pixels(&longer) > dark_pixels(&with_text));
    }

    #[test]
    fn same_svg_gives_same_bytes() {
        let svg = bar_chart_svg(&sample_chart());
        let a = svg_to_png(&svg, 2.0).unwrap();
        let b = svg_to_png(&svg, 2.0).unwrap();
        assert_eq!(a, b);
    }
}
