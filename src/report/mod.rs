//! A validation report on disk, what a user shows a colleague: a first
//! screen for the whole rig (one table, a 3-D picture of the rig), then a
//! section per camera with its verdict line on top, its residual vector
//! field, residual histogram against the corner noise, per-view bars,
//! coverage map and projection-uncertainty map, each as PNG and SVG.
//!
//! The report is built as named stages: [`plan`] (the sections and their
//! verdicts), [`figures`] (the pictures), [`page`] (the HTML), and the
//! folder is published atomically: everything is written into a temporary
//! folder beside it, which is then renamed into place, so a reader never
//! sees half a report and a failed run leaves the old one.

use std::path::{Path, PathBuf};

use crate::bundle::Bundle;
use crate::fsutil::write_dir_atomic;
use crate::plot::PlotError;
use crate::projection_uncertainty::CameraUncertainty;
use crate::rig::Rig;
use crate::validation::ValidationReport;

mod figures;
mod page;
mod plan;
pub mod verdict;

pub use figures::ReportScale;
pub use plan::{Section, plan};
pub use verdict::CameraVerdict;

/// The file that marks a folder as a tagan report, which a new report may
/// replace.
pub const MARKER: &str = ".tagan-report";

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A picture failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// A file or folder could not be written.
    #[error("writing the report {path}: {message}")]
    Write {
        /// Path.
        path: PathBuf,
        /// Cause.
        message: String,
    },
    /// The folder holds something else, which a report does not replace.
    #[error(
        "report folder {0} exists, is not empty and is not a tagan report (no {MARKER}): choose a new or empty folder"
    )]
    NotAReport(PathBuf),
}

/// What a report is made from.
pub struct ReportInput<'a> {
    /// The page's title.
    pub title: &'a str,
    /// The rig.
    pub rig: &'a Rig,
    /// The bundle validated.
    pub bundle: &'a Bundle,
    /// Its validation on a capture set.
    pub validation: &'a ValidationReport,
    /// The projection uncertainty maps (any subset of the cameras).
    pub maps: &'a [CameraUncertainty],
}

/// Writes the report of `input` into the folder `dir` (replacing an
/// earlier report there); returns its `index.html`.
pub fn write_report(dir: &Path, input: &ReportInput<'_>) -> Result<PathBuf, ReportError> {
    let replace = match std::fs::read_dir(dir) {
        Ok(mut entries) => {
            let empty = entries.next().is_none();
            if !empty && !dir.join(MARKER).exists() {
                return Err(ReportError::NotAReport(dir.to_path_buf()));
            }
            !empty
        }
        Err(_) => false,
    };
    let sections = plan(input);
    let mut failure = None;
    let written = write_dir_atomic(dir, replace, |tmp| {
        fill(tmp, input, &sections).map_err(|e| {
            let message = e.to_string();
            failure = Some(e);
            std::io::Error::other(message)
        })
    });
    match (written, failure) {
        (Ok(()), _) => Ok(dir.join("index.html")),
        (Err(_), Some(e)) => Err(e),
        (Err(e), None) => Err(ReportError::Write {
            path: dir.to_path_buf(),
            message: e.to_string(),
        }),
    }
}

/// Writes every picture and the page into the staging folder `tmp`.
fn fill(tmp: &Path, input: &ReportInput<'_>, sections: &[Section<'_>]) -> Result<(), ReportError> {
    let scale = ReportScale::of(sections);
    let rig_picture = figures::rig_picture(tmp, input, sections)?;
    let mut html_sections = Vec::new();
    for s in sections {
        let pictures = figures::camera_figures(tmp, s, &scale)?;
        html_sections.push(page::camera_section(s, &pictures));
    }
    let html = page::page(input, sections, rig_picture.as_ref(), &html_sections);
    let write = |name: &str, bytes: &[u8]| {
        crate::fsutil::write_atomic(&tmp.join(name), bytes).map_err(|e| ReportError::Write {
            path: tmp.join(name),
            message: e.to_string(),
        })
    };
    write("index.html", html.as_bytes())?;
    write(MARKER, b"written by tagan validate --report\n")
}
