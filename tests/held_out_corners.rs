//! Which corners predict real views they were not fitted to? On real sets
//! nobody here made (OpenCV's stereo samples, vendored; the fisheye set
//! from `TAGAN_TEST_DATA`), tagan's own corners, from the saddle fit alone
//! and from the default detector (the edge model): leave one view out,
//! calibrate the lens on the rest, fit the held-out view's board pose to
//! its corners with that lens held, and score its corners. The held-out
//! residual carries the held-out view's corner noise and the lens's error
//! where that view looks; the training RMS would flatter the detector
//! whose corners the model overfits.

use std::path::Path;

use tagan::board::BoardSpec;
use tagan::calibrate::{
    CalibOptions, CameraViews, ViewCorners, calibrate_camera, residuals_with_fixed_model,
};
use tagan::camera::LensModel;
use tagan::detect::{Corner, DetectOptions, detect_files};

/// Held-out residuals over every leave-one-view-out fold: median of the
/// views' RMS, and the RMS over every held-out corner, px.
#[derive(Debug, Clone, Copy)]
struct HeldOut {
    views: usize,
    median_px: f64,
    rms_px: f64,
}

fn views(dir: &Path, names: &[String], board: &BoardSpec, opts: &DetectOptions) -> CameraViews {
    let paths: Vec<_> = names.iter().map(|n| dir.join(n)).collect();
    let views = detect_files(&paths, board, None, opts)
        .into_iter()
        .enumerate()
        .filter_map(|(k, r)| {
            let det = r.result.ok()?;
            let size = image::image_dimensions(&r.path).expect("image size");
            Some(ViewCorners {
                frame: k,
                label: r.path.display().to_string(),
                image_size: size,
                corners: det.corners.iter().map(Corner::observation).collect(),
            })
        })
        .collect();
    CameraViews {
        name: "camera".into(),
        views,
    }
}

fn leave_one_out(board: &BoardSpec, cam: &CameraViews, lens: LensModel) -> HeldOut {
    let opts = CalibOptions {
        lens,
        ..CalibOptions::default()
    };
    let mut rms = Vec::new();
    let (mut sq, mut n) = (0.0, 0usize);
    for k in 0..cam.views.len() {
        let mut train = cam.clone();
        let test = train.views.remove(k);
        let cal = calibrate_camera(board, &train, &opts).expect("a fold calibrates");
        let r =
            residuals_with_fixed_model(board, &cal.model, &[0.0; 2], std::slice::from_ref(&test));
        let r = r.first().expect("the held-out view's pose solves");
        rms.push(r.rms_px);
        sq += r.rms_px.powi(2) * r.points as f64;
        n += r.points;
    }
    rms.sort_by(f64::total_cmp);
    HeldOut {
        views: rms.len(),
        median_px: rms[rms.len() / 2],
        rms_px: (sq / n as f64).sqrt(),
    }
}

fn compare(set: &str, dir: &Path, names: &[String], board: &BoardSpec, lens: LensModel) {
    let saddle = DetectOptions {
        edge_model: false,
        ..DetectOptions::default()
    };
    let a = leave_one_out(board, &views(dir, names, board, &saddle), lens);
    let b = leave_one_out(
        board,
        &views(dir, names, board, &DetectOptions::default()),
        lens,
    );
    println!(
        "{set}: held-out (leave one view out, {} / {} views) median {:.4} / RMS {:.4} px with the saddle fit alone, median {:.4} / RMS {:.4} px with the default (edge model)",
        a.views, b.views, a.median_px, a.rms_px, b.median_px, b.rms_px
    );
    assert!(b.views >= a.views, "{set}: the default finds fewer boards");
    assert!(
        b.rms_px <= a.rms_px * 1.02 && b.median_px <= a.median_px * 1.02,
        "{set}: the default predicts held-out views worse: {b:?} vs {a:?}"
    );
}

fn checkerboard(cols: usize, rows: usize, square_m: f64) -> BoardSpec {
    BoardSpec::Checkerboard {
        cols,
        rows,
        square_m,
    }
}

#[test]
fn the_default_corners_predict_held_out_opencv_samples_no_worse() {
    let dir = tagan_runtime::testdata::vendored("opencv_samples_stereo");
    for side in ["left", "right"] {
        let names: Vec<String> = [1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14]
            .iter()
            .map(|k| format!("{side}{k:02}.jpg"))
            .collect();
        let board = checkerboard(9, 6, 0.025);
        compare(
            &format!("OpenCV {side}"),
            &dir,
            &names,
            &board,
            LensModel::BrownConrady,
        );
    }
}

#[test]
fn the_default_corners_predict_held_out_fisheye_views_no_worse() {
    let Some(dir) = tagan_runtime::testdata::image_set("fisheye_11x8_1280x960") else {
        return;
    };
    let names: Vec<String> = (1..=20).map(|k| format!("{k:03}.jpg")).collect();
    let board = checkerboard(11, 8, 1.0);
    compare(
        "fisheye (Kannala-Brandt)",
        &dir,
        &names,
        &board,
        LensModel::KannalaBrandt,
    );
}
