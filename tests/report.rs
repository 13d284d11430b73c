//! The validation report (issue 17): every picture stays on its canvas,
//! every file the page names exists, an unsolved camera and a camera
//! without views say so, and a folder that cannot be written leaves
//! nothing behind. The validation is made up here (seeded residuals on
//! the shipped bundle) so the figures meet huge and tiny residuals alike;
//! `tests/cli.rs` runs the whole `tagan validate --report` path.

use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tagan::bundle::{
    BoardWarp, Bundle, CameraStatus, LensCandidateRecord, LensChoiceRecord, ResidualStats,
};
use tagan::camera::LensModel;
use tagan::plot::{CornerMark, FieldCorner, ResidualField, ResidualHistogram, extents};
use tagan::report::{ReportError, ReportInput, ReportScale, write_report};
use tagan::rig::Rig;
use tagan::validation::{CameraValidation, CornerVector, ValidationReport, ViewValidation};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tagan_report_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn shipped() -> (Rig, Bundle) {
    let rig = tagan_runtime::testdata::rig("chiba-mvhand");
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("calibrations/chiba-mvhand.yaml");
    let bundle = Bundle::load(&path, &rig).unwrap();
    (rig, bundle)
}

/// A camera's validation: `views` views of a 9 x 6 grid with residuals of
/// about `sigma_px` per axis, one corner per view `outlier` times larger.
fn made_up(
    name: &str,
    resolution: [u32; 2],
    views: usize,
    sigma_px: f64,
    outlier: f64,
    seed: u64,
) -> CameraValidation {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (w, h) = (f64::from(resolution[0]), f64::from(resolution[1]));
    let mut vectors = Vec::new();
    let mut per_view = Vec::new();
    let mut norms = Vec::new();
    for f in 0..views {
        let (x0, y0) = (
            rng.random_range(0.0..0.4) * w,
            rng.random_range(0.0..0.4) * h,
        );
        let mut view_norms = Vec::new();
        for k in 0..54 {
            let pixel = [
                x0 + (k % 9) as f64 * 0.06 * w,
                y0 + (k / 9) as f64 * 0.09 * h,
            ];
            let s = if k == 0 { outlier * sigma_px } else { sigma_px };
            let residual = [
                s * rng.random_range(-1.7..1.7),
                s * rng.random_range(-1.7..1.7),
            ];
            view_norms.push(residual[0].hypot(residual[1]));
            vectors.push(CornerVector {
                frame: f,
                pixel,
                residual,
                projected: true,
            });
        }
        let rms = (view_norms.iter().map(|n| n * n).sum::<f64>() / 54.0).sqrt();
        per_view.push(ViewValidation {
            view: format!("captures/f{f:03}/{name}.png"),
            frame: f,
            rms_px: rms,
            max_px: view_norms.iter().copied().fold(0.0, f64::max),
            points: 54,
        });
        norms.extend(view_norms);
    }
    CameraValidation {
        name: name.to_string(),
        stats: ResidualStats::from_norms(&norms, views),
        per_view,
        worst: Vec::new(),
        closed_loop: None,
        status: CameraStatus::Ok,
        notes: Vec::new(),
        vectors,
        resolution,
    }
}

/// Every camera of the rig but the last, with residuals of 0.05 px except
/// the first camera's 40 px (a calibration gone wrong).
fn report_of(rig: &Rig) -> ValidationReport {
    let n = rig.cameras.len();
    let cameras = rig.cameras[..n - 1]
        .iter()
        .enumerate()
        .map(|(k, rc)| {
            let sigma = if k == 0 { 40.0 } else { 0.05 };
            let res = [rc.model.width, rc.model.height];
            made_up(&rc.name, res, 8, sigma, 12.0, k as u64)
        })
        .collect();
    ValidationReport {
        cameras,
        stereo_closed_loop: Default::default(),
    }
}

/// The `src` and `href` values of a page.
fn links(html: &str) -> Vec<String> {
    let mut out = Vec::new();
    for key in ["src=\"", "href=\""] {
        for part in html.split(key).skip(1) {
            if let Some(end) = part.find('"').filter(|_| !part.starts_with('#')) {
                out.push(part[..end].to_string());
            }
        }
    }
    out
}

/// The camera section `name` of a page (to the next section).
fn section<'a>(html: &'a str, name: &str) -> &'a str {
    let start = html
        .find(&format!("<div class=\"cam\" id=\"{name}\">"))
        .unwrap_or_else(|| panic!("no section for {name}"));
    let rest = &html[start + 1..];
    &html[start..start + 1 + rest.find("<div class=\"cam\"").unwrap_or(rest.len())]
}

#[test]
fn every_file_the_page_names_exists_and_every_camera_has_its_verdict() {
    let (rig, mut bundle) = shipped();
    let unsolved = rig.cameras[1].name.clone();
    let cam = bundle
        .cameras
        .iter_mut()
        .find(|c| c.name == unsolved)
        .unwrap();
    cam.status = CameraStatus::Unsolved;
    cam.notes.push("too few views".into());
    // Camera 0's lens chosen by held-out prediction, its board bowed: the
    // section shows the table and the bow.
    let chosen = &mut bundle.cameras[0];
    chosen.lens_choice = Some(LensChoiceRecord {
        folds: 5,
        candidates: vec![
            LensCandidateRecord {
                model: LensModel::BrownConrady,
                params: 9,
                median_rms_px: Some(0.1633),
                rms_px: Some(0.1704),
            },
            LensCandidateRecord {
                model: LensModel::DoubleSphere,
                params: 6,
                median_rms_px: None,
                rms_px: None,
            },
        ],
        chosen: LensModel::BrownConrady,
        why: "brown-conrady: the smallest median held-out RMS, 0.1633 px".into(),
    });
    chosen.board_warp = Some(BoardWarp {
        sag_m: [0.0613e-3, -0.1749e-3],
        std_m: [0.0187e-3, 0.0139e-3],
    });
    let validation = report_of(&rig);
    let dir = scratch("links").join("report");
    let input = ReportInput {
        title: "made-up validation",
        rig: &rig,
        bundle: &bundle,
        validation: &validation,
        maps: &[],
    };
    let index = write_report(&dir, &input).unwrap();
    let html = std::fs::read_to_string(&index).unwrap();
    let named = links(&html);
    assert!(named.len() > 4 * rig.cameras.len(), "{named:?}");
    for l in &named {
        assert!(
            dir.join(l).is_file(),
            "the page names {l}, which is not there"
        );
    }
    for ext in ["png", "svg"] {
        assert!(
            named.iter().any(|l| *l == format!("rig.{ext}")),
            "no rig picture .{ext}"
        );
    }
    // Every PNG has its SVG beside it.
    for l in named.iter().filter(|l| l.ends_with(".png")) {
        assert!(
            named.contains(&l.replace(".png", ".svg")),
            "{l} without SVG"
        );
    }
    let s = section(&html, &unsolved);
    assert!(s.contains("unsolved") && s.contains("too few views"), "{s}");
    let last = &rig.cameras.last().unwrap().name;
    let s = section(&html, last);
    assert!(s.contains("no views"), "{s}");
    assert!(
        !s.contains(".png"),
        "a camera without views has no pictures: {s}"
    );
    let bad = section(&html, &rig.cameras[0].name);
    for needle in [
        "Lens model by held-out prediction (5 contiguous folds)",
        "0.1633",
        "failed",
        "double-sphere",
        "smallest median held-out RMS",
        "Board bow (fitted with it): 0.061 &plusmn; 0.019 mm",
    ] {
        assert!(bad.contains(needle), "{needle}: {bad}");
    }
    assert!(
        bad.contains("warning") && bad.contains("x the calibration's"),
        "40 px is not ok: {bad}"
    );
    // The first screen: one table row per camera, with its status.
    for rc in &rig.cameras {
        assert!(
            html.contains(&format!("<a href=\"#{}\">", rc.name)),
            "{}",
            rc.name
        );
    }
}

#[test]
fn a_report_replaces_a_report_but_not_another_folder() {
    let (rig, bundle) = shipped();
    let validation = report_of(&rig);
    let input = ReportInput {
        title: "t",
        rig: &rig,
        bundle: &bundle,
        validation: &validation,
        maps: &[],
    };
    let root = scratch("replace");
    let dir = root.join("report");
    write_report(&dir, &input).unwrap();
    // A file of the earlier report that the new one does not write (a
    // camera gone from the bundle) goes with the old report.
    let marker = std::fs::read_to_string(dir.join(tagan::report::MARKER)).unwrap();
    std::fs::write(dir.join("gone_camera.png"), b"x").unwrap();
    std::fs::write(
        dir.join(tagan::report::MARKER),
        format!("{marker}gone_camera.png\n"),
    )
    .unwrap();
    write_report(&dir, &input).unwrap();
    assert!(
        !dir.join("gone_camera.png").exists(),
        "the old report is replaced whole"
    );
    // A file a user put into the report (notes, in a folder of their own
    // too) is not deleted: the report is refused naming them, untouched.
    std::fs::write(dir.join("notes.txt"), b"mine").unwrap();
    std::fs::create_dir_all(dir.join("mine")).unwrap();
    std::fs::write(dir.join("mine/photo.jpg"), b"mine").unwrap();
    let before = std::fs::read_dir(&dir).unwrap().count();
    let err = write_report(&dir, &input).unwrap_err();
    assert!(matches!(err, ReportError::ForeignFiles { .. }), "{err}");
    let msg = err.to_string();
    assert!(msg.contains("mine/photo.jpg, notes.txt"), "{msg}");
    assert_eq!(std::fs::read(dir.join("notes.txt")).unwrap(), b"mine");
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), before);
    std::fs::remove_file(dir.join("notes.txt")).unwrap();
    std::fs::remove_dir_all(dir.join("mine")).unwrap();
    write_report(&dir, &input).unwrap();
    // A folder of someone's files is refused, untouched.
    let theirs = root.join("photos");
    std::fs::create_dir_all(&theirs).unwrap();
    std::fs::write(theirs.join("holiday.jpg"), b"x").unwrap();
    let err = write_report(&theirs, &input).unwrap_err();
    assert!(matches!(err, ReportError::NotAReport(_)), "{err}");
    assert!(err.to_string().contains("photos"), "{err}");
    assert_eq!(std::fs::read_dir(&theirs).unwrap().count(), 1);
    // Below a file: cannot be written; the error names the folder and
    // nothing is left beside it.
    let file = root.join("plain_file");
    std::fs::write(&file, b"x").unwrap();
    let err = write_report(&file.join("report"), &input).unwrap_err();
    assert!(err.to_string().contains("plain_file"), "{err}");
    let left: Vec<_> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(left.iter().all(|n| !n.contains("tmp")), "{left:?}");
}

#[test]
fn residual_pictures_stay_on_the_canvas_at_any_size() {
    for (sigma, long) in [(0.02, false), (80.0, true), (1e-9, true), (1e7, false)] {
        let v = made_up("thumb_tip", [320, 200], 12, sigma, 30.0, 3);
        let mut corners: Vec<FieldCorner> = v
            .vectors
            .iter()
            .enumerate()
            .map(|(k, c)| FieldCorner {
                pixel: c.pixel,
                residual: c.residual,
                mark: [CornerMark::Inlier, CornerMark::Outlier, CornerMark::Lost][k % 3],
            })
            .collect();
        // A residual that is not finite is drawn as not projected.
        corners[3].residual = [f64::NAN, 1.0];
        // The report's own scale, clamped for these extremes.
        let scale = ReportScale::of_norms(
            v.vectors
                .iter()
                .map(|c| c.residual[0].hypot(c.residual[1]))
                .collect(),
        );
        let magnify = scale.magnify;
        let title = if long {
            "a camera with a very long name indeed, far too long to fit the canvas".repeat(3)
        } else {
            "thumb_tip".into()
        };
        let field = ResidualField {
            title: &title,
            resolution: v.resolution,
            corners: &corners,
            magnify,
            colour_max_px: scale.colour_max_px,
            outlier_px: Some(sigma * 3.0),
        };
        let out = extents::outside(&field).unwrap();
        assert!(out.is_empty(), "sigma {sigma}: {out:?}");
        let norms: Vec<f64> = v
            .vectors
            .iter()
            .map(|c| c.residual[0].hypot(c.residual[1]))
            .collect();
        let hist = ResidualHistogram {
            title: &title,
            norms_px: &norms,
            noise_sigma_px: Some(sigma),
        };
        let out = extents::outside(&hist).unwrap();
        assert!(out.is_empty(), "sigma {sigma}: {out:?}");
    }
}

#[test]
fn every_other_figure_stays_on_the_canvas_with_long_names_and_wide_ranges() {
    use tagan::plot::style::{BLUE, ORANGE};
    use tagan::plot::{
        AxisKind, CoverageMap, HBarPanel, HBars, Lines, Series, UncertaintyMapFigure,
    };
    use tagan::validation::CoverageGrid;
    let long = "camera_with_a_name_long_enough_to_run_off_any_reasonable_canvas ".repeat(3);
    for scale in [1e-6, 1.0, 1e7] {
        let pts: Vec<(f64, f64)> = (0..200)
            .map(|k| (k as f64 * scale, (k as f64 * 0.1).sin() * scale))
            .collect();
        let series = [
            Series {
                label: &long,
                points: &pts,
                colour: BLUE,
                dashed: false,
            },
            Series {
                label: "the model",
                points: &pts[..50],
                colour: ORANGE,
                dashed: true,
            },
        ];
        for x_kind in [AxisKind::Plain, AxisKind::Seconds] {
            let fig = Lines {
                title: &long,
                x_label: &long,
                x_kind,
                y_label: "y (m)",
                series: &series,
            };
            let out = extents::outside(&fig).unwrap();
            assert!(out.is_empty(), "lines at {scale} ({x_kind:?}): {out:?}");
        }
        let labels: Vec<String> = (0..40)
            .map(|k| format!("captures/session_{k:03}/{long}"))
            .collect();
        let values: Vec<Option<f64>> = (0..40)
            .map(|k| (k % 7 != 3).then_some(k as f64 * scale))
            .collect();
        let panels = [HBarPanel {
            title: "RMS",
            unit: "px",
            values: &values,
            max: None,
            threshold: Some((10.0 * scale, &long)),
        }];
        let fig = HBars {
            title: &long,
            labels: &labels,
            panels: &panels,
        };
        let out = extents::outside(&fig).unwrap();
        assert!(out.is_empty(), "bars at {scale}: {out:?}");
    }
    for resolution in [[320, 200], [512, 512], [4000, 100]] {
        let view: Vec<[f64; 2]> = (0..50).map(|k| [k as f64 * 7.0, k as f64 * 3.0]).collect();
        let grid = CoverageGrid::of(resolution, [view.as_slice()]);
        let fig = CoverageMap {
            title: &long,
            grid: &grid,
        };
        let out = extents::outside(&fig).unwrap();
        assert!(out.is_empty(), "coverage {resolution:?}: {out:?}");
    }
    let (cols, rows) = (33usize, 21usize);
    let sigma: Vec<f64> = (0..cols * rows)
        .map(|k| 1e-4 * 10f64.powf((k % cols) as f64 / 4.0))
        .collect();
    let map = tagan::projection_uncertainty::UncertaintyMap {
        range_m: 0.3,
        step_px: 10.0,
        cols,
        rows,
        resolution: [320, 200],
        covariance: vec![None; sigma.len()],
        sigma_px: sigma,
        median_px: 0.1,
        worst_px: 1.0,
        worst_at: [0.0, 0.0],
    };
    let fig = UncertaintyMapFigure {
        title: &long,
        map: &map,
        residual_rms_px: Some(0.05),
    };
    let out = extents::outside(&fig).unwrap();
    assert!(out.is_empty(), "uncertainty: {out:?}");
}

#[test]
fn a_figure_is_written_as_a_pair_or_not_at_all() {
    use tagan::plot::{HBarPanel, HBars, write_figure};
    let dir = scratch("pair");
    std::fs::create_dir_all(&dir).unwrap();
    let labels = vec!["a".to_string()];
    let values = [Some(1.0)];
    let panels = [HBarPanel {
        title: "RMS",
        unit: "px",
        values: &values,
        max: None,
        threshold: None,
    }];
    let fig = HBars {
        title: "pair",
        labels: &labels,
        panels: &panels,
    };
    let files = write_figure(&dir.join("ok.png"), &fig).unwrap();
    assert!(files.png.is_file() && files.svg.is_file());
    // The SVG's name is taken by a folder: the error names it and the PNG
    // written just before is removed again.
    std::fs::create_dir_all(dir.join("bad.svg")).unwrap();
    let err = write_figure(&dir.join("bad.png"), &fig).unwrap_err();
    assert!(err.to_string().contains("bad.svg"), "{err}");
    assert!(!dir.join("bad.png").exists(), "a PNG without its SVG");
    let mut left: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["bad.svg", "ok.png", "ok.svg"], "no temporary files");
}
