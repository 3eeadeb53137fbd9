//! Publication figures: the paper's grasp scenes (Fig. 3(a), 4(a), 7(a)), task-point scatters
//! (Fig. 3(b), 4(b), 7(b)-10(b), with the task frame's axes) and singular-vector maps (Fig. 5).
//!
//! Every figure is written twice, as `<dir>/<stem>.svg` and `<dir>/<stem>.png`, both
//! [`FIGURE_SIZE_PX`] in size. The figure functions take plain data structs defined here, so they
//! depend on nothing else in the crate; all data are planar (`[f64; 2]` = `(x, y)`).
//!
//! Text is rendered with DejaVu Sans, embedded in the crate (`assets/fonts/`, Bitstream Vera
//! licence beside it) and registered with plotters as `sans-serif`: no system fonts, fontconfig or
//! pkg-config are needed, at build time or at run time.
//!
//! Robustness: non-finite coordinates are skipped (a polyline is split at them), degenerate ranges
//! are widened, and file-system problems are returned as [`FigureError`], never a panic.

pub mod from_analysis;
mod grasp;
pub mod html;
mod map;
mod robustness;
mod scatter;
mod scatter3d;
mod spatial;
mod util;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

pub use grasp::{ContactMark, GraspScene, SingularDirections, TaskFrame2, grasp_figure};
pub use map::{MapData, MapNode, map_figure};
pub use robustness::{HistogramPanel, ROBUSTNESS_FIGURE_SIZE_PX, RobustnessData, robustness_figure};
pub use scatter::{ScatterData, TaskFrameAxes, scatter_figure};
pub use scatter3d::{PRINCIPAL_PLANES, PrincipalFrame, SCATTER3_FIGURE_SIZE_PX, Scatter3Data, scatter3d_figure};
pub use spatial::{
    ContactMark3, FingerDrawing, SPATIAL_FIGURE_SIZE_PX, SingularArrow, SpatialScene, View, spatial_grasp_figure,
};

/// Size of every figure, pixels (width, height). The SVG uses the same user units.
pub const FIGURE_SIZE_PX: (u32, u32) = (1200, 900);

/// The embedded font (DejaVu Sans; licence in `assets/fonts/DejaVuSans-LICENSE.txt`).
const FONT_TTF: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
/// The family name the font is registered under; all text styles use it.
const FONT_FAMILY: &str = "sans-serif";

/// Where a figure was written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FigurePaths {
    /// The vector version, `<dir>/<stem>.svg`.
    pub svg: PathBuf,
    /// The raster version, `<dir>/<stem>.png`, [`FIGURE_SIZE_PX`] in size.
    pub png: PathBuf,
}

/// Why a figure could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FigureError {
    /// The input data cannot be drawn (e.g. a map grid whose node count does not match its axes).
    #[error("invalid figure input: {reason}")]
    InvalidInput {
        /// What is wrong.
        reason: String,
    },
    /// The output directory could not be created.
    #[error("cannot create figure directory {}: {io}", dir.display())]
    CreateDir {
        /// The directory.
        dir: PathBuf,
        /// The underlying error, in the message (not a `source`, so a chain of causes prints it
        /// once).
        io: std::io::Error,
    },
    /// An output file could not be written (or the PNG could not be encoded).
    #[error("cannot write figure file {}: {reason}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The underlying error, as text (I/O or image encoding).
        reason: String,
    },
    /// The embedded font could not be registered with plotters.
    #[error("the embedded font could not be registered with plotters")]
    Font,
    /// Plotters failed while drawing.
    #[error("drawing failed: {reason}")]
    Draw {
        /// Plotters' message.
        reason: String,
    },
}

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for FigureError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        FigureError::Draw { reason: e.to_string() }
    }
}

/// Registers the embedded font once per process.
fn ensure_font() -> Result<(), FigureError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok =
        *REGISTERED.get_or_init(|| plotters::style::register_font(FONT_FAMILY, FontStyle::Normal, FONT_TTF).is_ok());
    if ok { Ok(()) } else { Err(FigureError::Font) }
}

/// A figure that can be drawn onto any plotters backend.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError>;
}

/// Draws `fig` into `<dir>/<stem>.svg` and `<dir>/<stem>.png`, [`FIGURE_SIZE_PX`] in size.
fn write_figure(fig: &impl Figure, dir: &Path, stem: &str) -> Result<FigurePaths, FigureError> {
    write_figure_sized(fig, dir, stem, FIGURE_SIZE_PX)
}

/// Checks that `stem` is a plain file name (no path separators, not `.` or `..`).
fn check_stem(stem: &str) -> Result<(), FigureError> {
    if stem.is_empty() || stem.contains(['/', '\\']) || stem == "." || stem == ".." {
        return Err(FigureError::InvalidInput {
            reason: format!("file stem {stem:?} must be a non-empty name without path separators"),
        });
    }
    Ok(())
}

/// Draws `fig` into `<dir>/<stem>.svg` and `<dir>/<stem>.png`, `size` pixels (width, height); the
/// multi-panel 3-D figures need more room than [`FIGURE_SIZE_PX`].
fn write_figure_sized(fig: &impl Figure, dir: &Path, stem: &str, size: (u32, u32)) -> Result<FigurePaths, FigureError> {
    check_stem(stem)?;
    ensure_font()?;
    std::fs::create_dir_all(dir).map_err(|io| FigureError::CreateDir { dir: dir.to_path_buf(), io })?;

    let svg_path = dir.join(format!("{stem}.svg"));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE)?;
        fig.draw(&root)?;
        root.present()?;
    }
    crate::output::write(&svg_path, svg)
        .map_err(|e| FigureError::Write { path: svg_path.clone(), reason: e.to_string() })?;

    let png_path = dir.join(format!("{stem}.png"));
    // Encoded to a temporary name with the `.png` extension, renamed when complete.
    crate::output::persist_with(
        &png_path,
        |tmp| {
            let root = BitMapBackend::new(tmp, size).into_drawing_area();
            root.fill(&WHITE)?;
            fig.draw(&root)?;
            root.present().map_err(|e| FigureError::Write { path: png_path.clone(), reason: e.to_string() })
        },
        |e| FigureError::Write { path: png_path.clone(), reason: e.to_string() },
    )?;
    Ok(FigurePaths { svg: svg_path, png: png_path })
}

#[cfg(test)]
mod tests;
