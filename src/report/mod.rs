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
pub use verdict::{CameraVerdict, VerdictKind};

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
    /// The earlier report holds files it did not write (a user's notes),
    /// which replacing it would delete.
    #[error(
        "report folder {dir} holds files the earlier report did not write ({}): move them out or choose another folder",
        files.join(", ")
    )]
    ForeignFiles {
        /// The report folder.
        dir: PathBuf,
        /// Its files that no report wrote, relative to it.
        files: Vec<String>,
    },
}

/// The marker's first line; the files the report wrote follow, one per
/// line, so that a later report replaces exactly those.
const MARKER_HEAD: &str = "written by tagan validate --report; its files:";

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
    let replace = replaceable(dir)?;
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
    let mut marker = format!("{MARKER_HEAD}\n");
    for f in files_below(tmp).map_err(|e| ReportError::Write {
        path: tmp.to_path_buf(),
        message: e.to_string(),
    })? {
        marker.push_str(&f);
        marker.push('\n');
    }
    write(MARKER, marker.as_bytes())
}

/// Whether `dir` holds an earlier report to replace (`false`: it is
/// missing or empty). A folder without the marker is refused, and so is a
/// report holding files its marker does not list (an older tagan's marker
/// lists none: then every file but the marker counts as foreign).
fn replaceable(dir: &Path) -> Result<bool, ReportError> {
    let Ok(mut entries) = std::fs::read_dir(dir) else {
        return Ok(false);
    };
    if entries.next().is_none() {
        return Ok(false);
    }
    let Ok(marker) = std::fs::read_to_string(dir.join(MARKER)) else {
        return Err(ReportError::NotAReport(dir.to_path_buf()));
    };
    let written: std::collections::BTreeSet<&str> = marker
        .lines()
        .skip_while(|l| *l != MARKER_HEAD)
        .skip(1)
        .collect();
    let unreadable = |e: std::io::Error| ReportError::Write {
        path: dir.to_path_buf(),
        message: e.to_string(),
    };
    let foreign: Vec<String> = files_below(dir)
        .map_err(unreadable)?
        .into_iter()
        .filter(|f| f != MARKER && !written.contains(f.as_str()))
        .collect();
    if foreign.is_empty() {
        Ok(true)
    } else {
        Err(ReportError::ForeignFiles {
            dir: dir.to_path_buf(),
            files: foreign,
        })
    }
}

/// Every file (and symbolic link) below `dir`, relative to it with `/`
/// separators, sorted; symbolic links are not followed.
fn files_below(dir: &Path) -> std::io::Result<Vec<String>> {
    let mut out = Vec::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        for e in std::fs::read_dir(dir.join(&rel))? {
            let e = e?;
            let path = rel.join(e.file_name());
            if e.file_type()?.is_dir() {
                stack.push(path);
            } else {
                out.push(path.to_string_lossy().replace('\\', "/"));
            }
        }
    }
    out.sort();
    Ok(out)
}
