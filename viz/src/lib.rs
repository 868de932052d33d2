//! Pictures of runs and experiments, all written by this crate's own code as text:
//!
//! - [`chart`]: grouped bar charts with error bars and line charts, as SVG;
//! - [`png`]: any of those SVGs (or a step picture) rasterised to PNG, with an embedded font so
//!   the result does not depend on the fonts of the machine;
//! - [`replay`]: the self-contained `replay.html` of a run and a static SVG of one step.
//!
//! **Invariant:** output depends only on the inputs (no clock, no randomness, no HashMap
//! order), so the same run or experiment gives byte-identical pictures.

pub mod chart;
pub mod png;
pub mod replay;
