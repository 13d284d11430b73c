//! Pictures a person would rather look at than read: residual vector
//! fields, residual histograms, per-view bars, coverage and uncertainty
//! maps, the rig in 3-D, and time series (the paper's Fig. 7 and 8).
//!
//! One path for every picture: a [`Figure`] draws itself on any plotters
//! backend; [`write_figure`] writes it as PNG (the font is embedded: DejaVu
//! Sans Mono, `assets/fonts`) and as SVG beside it, both atomically; and
//! [`extents::outside`] draws it on a recording backend to prove that no
//! element (text, line, marker) leaves the canvas. Sizes are in canvas
//! pixels and stay readable at 100 % zoom: text is at least
//! [`style::TICK`] px.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::fsutil::write_atomic;

mod bars;
mod coverage;
pub mod extents;
mod histogram;
mod image_axes;
pub mod legend;
mod lines;
mod residual_field;
mod rig_picture;
pub mod style;
mod uncertainty_map;

pub use bars::{HBarPanel, HBars, ViewRmsBars};
pub use coverage::CoverageMap;
pub use histogram::ResidualHistogram;
pub use lines::{AxisKind, Lines, Series};
pub use residual_field::{CornerMark, FieldCorner, ResidualField};
pub use rig_picture::{BOARD, RigCamera, RigPicture, swatch};
pub use uncertainty_map::UncertaintyMapFigure;

/// Why a picture could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Drawing failed.
    #[error("plotting {path}: {message}")]
    Draw {
        /// Output file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// Writing failed.
    #[error("writing {path}: {message}")]
    Write {
        /// Output file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// A picture: its canvas size and how to draw it on any backend.
pub trait Figure {
    /// Canvas `(width, height)`, px.
    fn size(&self) -> (u32, u32);
    /// Draws on `root` (already white).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSansMono.ttf");
static REGISTER: Once = Once::new();

/// Registers the embedded font as `sans-serif` (once).
pub(crate) fn register_font() {
    REGISTER.call_once(|| {
        // A failure leaves text undrawn; the charts are still written.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// The files [`write_figure`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureFiles {
    /// The PNG.
    pub png: PathBuf,
    /// The SVG beside it (same stem).
    pub svg: PathBuf,
}

/// Writes `fig` to `png` and, beside it, to the same stem with `.svg`:
/// both drawn before either is written, each written atomically, and the
/// PNG removed again if the SVG cannot be written (never one without the
/// other, unless an earlier pair was there).
pub fn write_figure(png: &Path, fig: &impl Figure) -> Result<FigureFiles, PlotError> {
    let svg = png.with_extension("svg");
    let (png_data, svg_data) = (png_bytes(png, fig)?, svg_text(&svg, fig)?);
    let had_png = png.exists();
    write_atomic(png, &png_data).map_err(|e| PlotError::Write {
        path: png.to_path_buf(),
        message: e.to_string(),
    })?;
    if let Err(e) = write_atomic(&svg, svg_data.as_bytes()) {
        if !had_png {
            let _ = std::fs::remove_file(png);
        }
        return Err(PlotError::Write {
            path: svg,
            message: e.to_string(),
        });
    }
    Ok(FigureFiles {
        png: png.to_path_buf(),
        svg,
    })
}

fn draw_error(path: &Path) -> impl Fn(String) -> PlotError + '_ {
    move |message| PlotError::Draw {
        path: path.to_path_buf(),
        message,
    }
}

/// Draws `fig` on `root`: white, the figure, presented.
fn draw_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &impl Figure,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(e2s)?;
    fig.draw(root)?;
    root.present().map_err(e2s)
}

/// `fig` encoded as PNG (`path` names it in errors).
pub fn png_bytes(path: &Path, fig: &impl Figure) -> Result<Vec<u8>, PlotError> {
    register_font();
    let (w, h) = fig.size();
    let mut buf = vec![255u8; (w as usize) * (h as usize) * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw_on(&root, fig).map_err(draw_error(path))?;
    }
    let img = image::RgbImage::from_raw(w, h, buf)
        .ok_or_else(|| draw_error(path)("canvas size mismatch".into()))?;
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .map_err(|e| PlotError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    Ok(bytes)
}

/// `fig` as an SVG document (`path` names it in errors).
pub fn svg_text(path: &Path, fig: &impl Figure) -> Result<String, PlotError> {
    register_font();
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, fig.size()).into_drawing_area();
        draw_on(&root, fig).map_err(draw_error(path))?;
    }
    Ok(text)
}

/// A plotters error as text.
pub(crate) fn e2s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}
