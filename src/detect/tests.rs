//! Detector tests: real sets against OpenCV's reference corners, synthetic
//! renders against exact truth, and bad inputs.

use super::*;
use std::path::PathBuf;

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data");

fn data(rel: &str) -> PathBuf {
    let p = PathBuf::from(DATA).join(rel);
    assert!(
        p.exists(),
        "real data missing: {} (the public calibration sets must be at ../shared/data, see its README.md)",
        p.display()
    );
    p
}

fn reference() -> serde_json::Value {
    let p = data("opencv-reference.json");
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn pts(v: &serde_json::Value) -> Vec<Vector2<f64>> {
    v.as_array()
        .map(|a| {
            a.iter()
                .filter_map(|p| {
                    let p = p.as_array()?;
                    // OpenCV stores (N, 1, 2) or (N, 2).
                    let p = if p.len() == 1 { p[0].as_array()? } else { p };
                    Some(Vector2::new(p.first()?.as_f64()?, p.get(1)?.as_f64()?))
                })
                .collect()
        })
        .unwrap_or_default()
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Errors of `det` against `truth` under the board symmetry (identity or
/// reversal) that fits best; returns (errors, reversed).
fn match_orientation(det: &Detection, truth: &[Vector2<f64>]) -> (Vec<f64>, bool) {
    let n = truth.len();
    assert_eq!(det.corners.len(), n);
    let errs = |rev: bool| -> Vec<f64> {
        det.corners
            .iter()
            .enumerate()
            .map(|(k, c)| (c.px - truth[if rev { n - 1 - k } else { k }]).norm())
            .collect()
    };
    let (a, b) = (errs(false), errs(true));
    let (sa, sb): (f64, f64) = (a.iter().sum(), b.iter().sum());
    if sa <= sb { (a, false) } else { (b, true) }
}

struct SetFigures {
    found: usize,
    total: usize,
    median: f64,
    p95: f64,
    orientations: Vec<bool>,
}

fn run_set(folder: &str, set: &str, cols: usize, rows: usize, names: &[String]) -> SetFigures {
    let refj = reference();
    let per = &refj[folder][set]["per_image"];
    let paths: Vec<PathBuf> = names.iter().map(|n| data(&format!("{folder}/{n}"))).collect();
    let board = BoardSpec::Checkerboard {
        cols,
        rows,
        square_m: 0.025,
    };
    let results = detect_files(&paths, &board, None, &DetectOptions::default());
    let mut errs = Vec::new();
    let mut found = 0;
    let mut orientations = Vec::new();
    for (name, r) in names.iter().zip(&results) {
        match &r.result {
            Ok(det) => {
                found += 1;
                assert_eq!(det.corners.len(), cols * rows, "{name}");
                let truth = pts(&per[name]["corners_subpix"]);
                if truth.len() == cols * rows {
                    let (e, rev) = match_orientation(det, &truth);
                    orientations.push(rev);
                    let mut ee = e.clone();
                    eprintln!(
                        "{name}: median {:.3} max {:.3} ({:?})",
                        quantile(&mut ee, 0.5),
                        quantile(&mut ee, 1.0),
                        det.origin
                    );
                    errs.extend(e);
                }
            }
            Err(e) => eprintln!("{name}: {e}"),
        }
    }
    let median = quantile(&mut errs, 0.5);
    let p95 = quantile(&mut errs, 0.95);
    SetFigures {
        found,
        total: names.len(),
        median,
        p95,
        orientations,
    }
}

fn names(prefix: &str) -> Vec<String> {
    [1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14]
        .iter()
        .map(|i| format!("{prefix}{i:02}.jpg"))
        .collect()
}

#[test]
fn opencv_stereo_samples_all_found_and_close_to_cornersubpix() {
    for side in ["left", "right"] {
        let f = run_set("opencv_samples_stereo", side, 9, 6, &names(side));
        eprintln!(
            "{side}: found {}/{}, vs OpenCV cornerSubPix median {:.3} px, p95 {:.3} px",
            f.found, f.total, f.median, f.p95
        );
        assert_eq!(f.found, 13, "{side}: boards found");
        assert!(f.median <= 0.15, "{side}: median {}", f.median);
        // 9x6 has odd parity: the colour rule fixes one origin for all views.
        assert!(
            f.orientations.iter().all(|&o| o == f.orientations[0]),
            "{side}: origin not consistent across views: {:?}",
            f.orientations
        );
    }
}

#[test]
fn fisheye_set_found_and_close_to_cornersubpix() {
    let names: Vec<String> = (1..=20).map(|i| format!("{i:03}.jpg")).collect();
    let f = run_set("fisheye_11x8_1280x960", "mono", 11, 8, &names);
    eprintln!(
        "fisheye: found {}/{}, vs OpenCV cornerSubPix median {:.3} px, p95 {:.3} px",
        f.found, f.total, f.median, f.p95
    );
    assert!(f.found >= 18, "fisheye boards found {}", f.found);
    assert!(f.median <= 0.15, "fisheye median {}", f.median);
    assert!(f.orientations.iter().all(|&o| o == f.orientations[0]));
}
