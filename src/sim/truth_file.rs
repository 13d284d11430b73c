//! Where the world's true calibration (the truth bundle the simulated
//! cameras image the ball with) is found for a bundle: the one rule
//! `tagan catch` and the window's Catch tab share.
//!
//! In order: a path the user gave; `NAME.truth.yaml` beside the bundle
//! `NAME.yaml` (the shipped `calibrations/chiba-mvhand.yaml` and its
//! `chiba-mvhand.truth.yaml`); `truth.yaml` beside the capture set's
//! manifest (what `tagan synth` writes).

use std::fmt;
use std::path::{Path, PathBuf};

/// The file name `tagan synth` writes its truth bundle under, beside the
/// capture set's manifest.
pub const SYNTH_TRUTH_FILE: &str = "truth.yaml";

/// Where a truth bundle's path came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TruthSource {
    /// Given by the user (`--truth`, or typed in the window).
    Given,
    /// `NAME.truth.yaml` beside the bundle `NAME.yaml`.
    BesideBundle,
    /// `truth.yaml` beside the capture set's manifest.
    BesideCaptureSet,
}

impl TruthSource {
    /// How the path was had, for a status line.
    pub fn how(self) -> &'static str {
        match self {
            TruthSource::Given => "given",
            TruthSource::BesideBundle => "found beside the bundle",
            TruthSource::BesideCaptureSet => "found beside the capture set",
        }
    }
}

/// A truth bundle's path and where it came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TruthFile {
    /// The file.
    pub path: PathBuf,
    /// How it was had.
    pub source: TruthSource,
}

impl fmt::Display for TruthFile {
    /// `truth: PATH (found beside the bundle)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "truth: {} ({})", self.path.display(), self.source.how())
    }
}

/// The truth file beside the bundle `bundle`: `NAME.truth.yaml` for
/// `NAME.yaml` (whether or not it exists).
pub fn beside_bundle(bundle: &Path) -> PathBuf {
    bundle.with_extension("truth.yaml")
}

/// The truth of a simulation: `given` if there is one (it is not checked
/// here: loading it says what is wrong), else the first that exists of
/// [`beside_bundle`] of `bundle` and `truth.yaml` beside the manifest
/// `capture_set`; `None` when there is none.
pub fn find_truth(
    given: Option<&Path>,
    bundle: Option<&Path>,
    capture_set: Option<&Path>,
) -> Option<TruthFile> {
    if let Some(p) = given {
        return Some(TruthFile {
            path: p.to_path_buf(),
            source: TruthSource::Given,
        });
    }
    let found = |path: PathBuf, source| path.is_file().then_some(TruthFile { path, source });
    bundle
        .and_then(|b| found(beside_bundle(b), TruthSource::BesideBundle))
        .or_else(|| {
            let dir = capture_set?.parent()?;
            found(dir.join(SYNTH_TRUTH_FILE), TruthSource::BesideCaptureSet)
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An empty scratch folder for one test.
    fn scratch(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("tagan-truth-file-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn the_shipped_bundles_truth_is_found_beside_it() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let bundle = root.join("calibrations/chiba-mvhand.yaml");
        let t = find_truth(None, Some(&bundle), None).expect("the shipped truth");
        assert_eq!(t.path, root.join("calibrations/chiba-mvhand.truth.yaml"));
        assert_eq!(t.source, TruthSource::BesideBundle);
        assert!(
            t.to_string()
                .ends_with("chiba-mvhand.truth.yaml (found beside the bundle)")
        );
    }

    #[test]
    fn no_truth_beside_the_bundle_or_the_capture_set_is_none() {
        let d = scratch("none");
        let bundle = d.join("cal.yaml");
        std::fs::write(&bundle, "").unwrap();
        // A folder of the truth's name is no truth.
        std::fs::create_dir_all(d.join("cal.truth.yaml")).unwrap();
        assert_eq!(
            find_truth(None, Some(&bundle), Some(&d.join("captures.yaml"))),
            None
        );
        assert_eq!(find_truth(None, None, None), None);
    }

    #[test]
    fn the_capture_sets_truth_is_found_when_the_bundle_has_none() {
        let d = scratch("set");
        let manifest = d.join("captures.yaml");
        std::fs::write(d.join("truth.yaml"), "").unwrap();
        let t = find_truth(None, Some(&d.join("other/cal.yaml")), Some(&manifest)).unwrap();
        assert_eq!(t.path, d.join("truth.yaml"));
        assert_eq!(t.source, TruthSource::BesideCaptureSet);
        // Beside the bundle comes first.
        std::fs::write(d.join("cal.truth.yaml"), "").unwrap();
        let t = find_truth(None, Some(&d.join("cal.yaml")), Some(&manifest)).unwrap();
        assert_eq!(t.source, TruthSource::BesideBundle);
    }

    #[test]
    fn a_given_truth_overrides_the_one_found() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let bundle = root.join("calibrations/chiba-mvhand.yaml");
        let given = Path::new("elsewhere/mine.yaml");
        let t = find_truth(Some(given), Some(&bundle), None).unwrap();
        assert_eq!(t.path, given);
        assert_eq!(t.source, TruthSource::Given);
        assert_eq!(t.to_string(), "truth: elsewhere/mine.yaml (given)");
    }
}
