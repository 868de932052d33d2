//! SVG to PNG.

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

/// Rasterises `svg` at `scale` (1.0: one pixel per SVG unit) and encodes it as PNG.
pub fn svg_to_png(svg: &str, scale: f32) -> Result<Vec<u8>, PngError> {
    let _ = (svg, scale);
    todo!("implemented in png.rs")
}
