//! `hpr render`: a run folder as a replay page, or one step as a picture.
//!
//! A large run's page keeps its data in a sidecar next to it (`replay.html` loads
//! `replay.data.js`, see `viz::replay::SIDECAR_BYTES`); both are written, and both are listed.

use crate::exit::ExitError;
use std::path::{Path, PathBuf};
use viz::replay::RunRecord;

/// What `hpr render` was asked for.
pub struct RenderRequest {
    pub run_dir: PathBuf,
    pub output: Option<PathBuf>,
    /// A static picture of this step instead of the replay page.
    pub step: Option<u32>,
}

/// Writes the page or the pictures and returns the files written.
pub fn render(request: &RenderRequest) -> anyhow::Result<Vec<PathBuf>> {
    let run = RunRecord::load(&request.run_dir).map_err(|e| ExitError::bad_input(e.to_string()))?;
    match request.step {
        None => {
            let path = request.output.clone().unwrap_or_else(|| request.run_dir.join("replay.html"));
            let sidecar_path = path.with_extension("data.js");
            let sidecar_name = sidecar_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let page = viz::replay::replay_page(&run, &sidecar_name, viz::replay::DataPlacement::Auto)
                .map_err(|e| ExitError::bad_input(e.to_string()))?;
            let mut written = Vec::new();
            // The sidecar first: a page is never left pointing at data that is not there yet.
            if let Some(sidecar) = &page.sidecar {
                write(&sidecar_path, sidecar.as_bytes())?;
                written.push(sidecar_path);
            }
            write(&path, page.html.as_bytes())?;
            written.insert(0, path);
            Ok(written)
        }
        Some(step) => {
            let svg = viz::replay::step_svg(&run, step).map_err(|e| ExitError::bad_input(e.to_string()))?;
            // `-o fig.svg` or `-o fig.png`: both pictures, side by side.
            let named = request.output.clone().unwrap_or_else(|| request.run_dir.join(format!("step-{step:03}.svg")));
            let (svg_path, png_path) = (named.with_extension("svg"), named.with_extension("png"));
            let png = viz::png::svg_to_png(&svg, 2.0).map_err(|e| ExitError::failed(e.to_string()))?;
            write(&svg_path, svg.as_bytes())?;
            write(&png_path, &png)?;
            Ok(vec![svg_path, png_path])
        }
    }
}

/// Writing fails as a run failure (exit 3), naming the file; the file is written whole or not
/// at all (a full disk leaves no truncated page).
fn write(path: &Path, bytes: &[u8]) -> Result<(), ExitError> {
    let failed = |what: &Path, e: std::io::Error| ExitError::failed(format!("{}: {e}", what.display()));
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| failed(parent, e))?;
    }
    sim::output::write_atomically(path, bytes).map_err(|e| failed(path, e))
}

#[derive(clap::Args)]
pub struct RenderArgs {
    /// A folder written by `hpr run`.
    run_dir: PathBuf,
    /// Output file (default: RUN_DIR/replay.html, or RUN_DIR/step-TTT.svg with --step).
    #[arg(short = 'o', long = "output")]
    output: Option<PathBuf>,
    /// Draw this step only, as SVG and PNG (the PNG beside the SVG).
    #[arg(long)]
    step: Option<u32>,
}

pub fn exec(args: RenderArgs) -> anyhow::Result<()> {
    let request = RenderRequest { run_dir: args.run_dir, output: args.output, step: args.step };
    for path in render(&request)? {
        out!("wrote {}", path.display());
    }
    Ok(())
}
