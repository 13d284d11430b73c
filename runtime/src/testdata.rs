//! Where tests and benchmarks find real data, and the fixtures they share.
//!
//! Two kinds of real data:
//! * **vendored**: sets whose licence allows it (OpenCV's sample stereo
//!   images and the reference figures OpenCV gives on them) ship under
//!   `tests/data/` and are always present in a clone;
//! * **external**: sets made by others without a licence to copy (the
//!   fisheye set, the Franka hand-eye recordings) stay outside the
//!   repository, in the folder named by `TAGAN_TEST_DATA` (default
//!   `../shared/data` beside the project). A test that needs one and does
//!   not find it prints one `skipped:` line on the terminal (past the test
//!   harness's capture) and passes; under `TAGAN_REQUIRE_TEST_DATA=1`
//!   (set by `.ci/run`) it fails instead, so CI never skips silently.
//!
//! Test-only: compiled under `cfg(test)` (this crate's unit tests) or the
//! cargo feature `testdata`, which the workspace turns on only through its
//! dev-dependencies, so unit tests, integration tests and benches of every
//! crate share one copy and no release build contains it. Its helpers
//! panic on a broken clone, as a test should.

use std::io::Write;
use std::path::{Path, PathBuf};

use nalgebra::Point3;

use crate::bundle::Bundle;
use crate::camera::CameraModel;
use crate::controller::catch_planner::NormalIk;
use crate::controller::kalman::FlightModel;
use crate::controller::{HandMeasurement, JointVec, StereoMeasurement};
use crate::geometry::{Iso3, Vec3};
use crate::rig::{CameraKind, Rig};

/// The project root at build time (the workspace root: this crate sits in
/// its `runtime/` folder; tests and benches run from it).
const PROJECT_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

/// The vendored data sets: `tests/data/`.
pub fn vendored_dir() -> PathBuf {
    Path::new(PROJECT_DIR).join("tests").join("data")
}

/// A vendored file or folder; panics (a broken clone) if it is missing.
pub fn vendored(rel: &str) -> PathBuf {
    let p = vendored_dir().join(rel);
    assert!(
        p.exists(),
        "vendored test data missing: {} (it ships with the repository under tests/data)",
        p.display()
    );
    p
}

/// The external data folder: `TAGAN_TEST_DATA`, else `../shared/data`
/// beside the project.
pub fn external_dir() -> PathBuf {
    match std::env::var_os("TAGAN_TEST_DATA") {
        Some(dir) if !dir.is_empty() => PathBuf::from(dir),
        _ => Path::new(PROJECT_DIR)
            .join("..")
            .join("shared")
            .join("data"),
    }
}

/// Whether `TAGAN_REQUIRE_TEST_DATA=1` makes absent external data a failure.
pub fn external_required() -> bool {
    std::env::var("TAGAN_REQUIRE_TEST_DATA").is_ok_and(|v| v == "1")
}

/// An external file or folder, or `None` after printing why the calling
/// test skips. Panics instead when [`external_required`].
pub fn external(rel: &str) -> Option<PathBuf> {
    let p = external_dir().join(rel);
    if p.exists() {
        return Some(p);
    }
    let test = std::thread::current()
        .name()
        .unwrap_or("a test")
        .to_string();
    let why = format!(
        "{test}: external test data {} not found (set TAGAN_TEST_DATA to the folder of the public sets)",
        p.display()
    );
    assert!(
        !external_required(),
        "{why}; TAGAN_REQUIRE_TEST_DATA=1 forbids skipping"
    );
    // Straight to the terminal: libtest captures `eprintln!`, and a skip
    // nobody sees is a silent skip.
    let _ = writeln!(std::io::stderr().lock(), "skipped: {why}");
    None
}

/// Reads a JSON file, panicking with its path on failure (test helper).
pub fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{} is not JSON: {e}", path.display()))
}

/// Sections of OpenCV's reference figures that are vendored (their data
/// set ships in `tests/data`).
const VENDORED_REFERENCE_SECTIONS: &[&str] = &["meta", "opencv_samples_stereo"];

/// One top-level section of OpenCV's reference figures
/// (`opencv-reference.json`): from the vendored copy for the vendored sets,
/// else from the external folder (`None`: skipped, see [`external`]).
pub fn opencv_reference(section: &str) -> Option<serde_json::Value> {
    let path = if VENDORED_REFERENCE_SECTIONS.contains(&section) {
        vendored("opencv_samples_stereo/opencv-reference.json")
    } else {
        external("opencv-reference.json")?
    };
    let mut doc = read_json(&path);
    let value = doc
        .get_mut(section)
        .map(serde_json::Value::take)
        .unwrap_or_else(|| panic!("{} has no section `{section}`", path.display()));
    Some(value)
}

/// The folder of a real image set: vendored when it ships with the
/// repository (`opencv_samples_stereo`), else external.
pub fn image_set(name: &str) -> Option<PathBuf> {
    let local = vendored_dir().join(name);
    if local.is_dir() {
        return Some(local);
    }
    external(name)
}

/// OpenCV's `calibrateCamera` lens of the left sample camera (640x480,
/// 5 coefficients, rounded as the README quotes it): the fixture lens of
/// the camera, PnP and benchmark tests.
pub fn opencv_left_camera() -> CameraModel {
    CameraModel::new(
        crate::camera::LensModel::BrownConrady,
        640,
        480,
        536.07,
        536.02,
        342.37,
        235.54,
        &[-0.2651, -0.0467, 0.0018, -0.0003, 0.2523],
    )
    .expect("a valid lens")
}

/// OpenCV's rational model with all eight coefficients non-zero (640x480):
/// the fixture of the camera and lens-choice tests.
pub fn opencv_rational_lens() -> CameraModel {
    CameraModel::new(
        crate::camera::LensModel::OpencvRational,
        640,
        480,
        530.0,
        531.0,
        321.0,
        241.0,
        &[-0.25, 0.08, 0.001, -0.0005, -0.01, 0.05, 0.01, 0.002],
    )
    .expect("a valid lens")
}

/// A closed-form fisheye fixture of `width x height` with focal length `f`
/// (principal point at the centre): the double sphere `(xi, alpha) = (-0.2,
/// 0.59)` (values of the kind Basalt finds on a T265) or EUCM `(alpha, beta)
/// = (0.6, 1.1)`.
pub fn closed_form_fisheye(
    lens: crate::camera::LensModel,
    width: u32,
    height: u32,
    f: f64,
) -> CameraModel {
    let d = match lens {
        crate::camera::LensModel::DoubleSphere => [-0.2, 0.59],
        _ => [0.6, 1.1],
    };
    CameraModel::new(
        lens,
        width,
        height,
        f,
        f * 1.0015,
        (width as f64 - 1.0) / 2.0,
        (height as f64 - 1.0) / 2.0,
        &d,
    )
    .expect("a valid lens")
}

/// A bundled rig directory (`rigs/NAME`).
pub fn rig_dir(name: &str) -> PathBuf {
    Path::new(PROJECT_DIR).join("rigs").join(name)
}

/// The bundled rig `rigs/NAME`, loaded (panics in a test if it does not
/// load: the shipped rigs always do).
pub fn rig(name: &str) -> crate::rig::Rig {
    crate::rig::Rig::load(&rig_dir(name)).unwrap_or_else(|e| panic!("bundled rig {name}: {e}"))
}

/// The shared test throw: a ball from (1.55, 0, 0.75) m through the catch
/// point (0.47, 0, 0.5) m at t = 0.5 s under gravity alone, seen through a
/// bundle's cameras with exact projections (the controller's world is the
/// bundle here: no calibration error). Used by the controller tests, the
/// allocation test and the controller benchmark.
pub struct Throw {
    /// The stereo pair (left, right): lens and `world_from_cam`.
    pub stereo: [(CameraModel, Iso3); 2],
    /// Hand cameras in rig order: lens and `tool_from_cam` (`None`: not in
    /// the bundle).
    pub hand: Vec<Option<(CameraModel, Iso3)>>,
    /// Release point (m, world).
    pub p0: Vec3,
    /// Release velocity (m/s, world).
    pub v0: Vec3,
    /// The ball's flight.
    pub model: FlightModel,
}

impl Throw {
    /// The catch point the throw passes through (m, world).
    pub const AIM: [f64; 3] = [0.47, 0.0, 0.5];
    /// When it passes through it (s).
    pub const T_AIM: f64 = 0.5;

    /// The throw through [`Throw::AIM`] seen by `bundle`'s cameras.
    pub fn new(rig: &Rig, bundle: &Bundle) -> Throw {
        let calibrated = |name: &str| {
            bundle
                .calibrated_camera(rig, name)
                .ok()
                .map(|cc| (cc.model, cc.parent_from_cam))
        };
        let ext: Vec<_> = rig
            .cameras_of(CameraKind::External)
            .map(|c| calibrated(&c.name).expect("every external camera is in the bundle"))
            .collect();
        let hand = rig
            .cameras_of(CameraKind::Hand)
            .map(|c| calibrated(&c.name))
            .collect();
        let model = FlightModel {
            gravity: Vec3::new(0.0, 0.0, -9.81),
            drag_per_m: 0.0,
        };
        let (p0, aim, tf) = (
            Vec3::new(1.55, 0.0, 0.75),
            Vec3::from(Self::AIM),
            Self::T_AIM,
        );
        let v0 = (aim - p0 - model.gravity * (0.5 * tf * tf)) / tf;
        Throw {
            stereo: [ext[0], ext[1]],
            hand,
            p0,
            v0,
            model,
        }
    }

    /// The ball at `t` (m, world).
    pub fn ball(&self, t: f64) -> Vec3 {
        self.model.propagate(&self.p0, &self.v0, t).0
    }

    /// The stereo pair's exact image of the ball at `t`, if both see it.
    pub fn stereo(&self, t: f64) -> Option<StereoMeasurement> {
        let b = self.ball(t);
        let pr = |(m, p): &(CameraModel, Iso3)| {
            m.project(&(p.inverse() * Point3::from(b)).coords)
                .filter(|uv| m.in_image(uv, 0.0))
        };
        let (l, r) = (pr(&self.stereo[0])?, pr(&self.stereo[1])?);
        Some(StereoMeasurement {
            t_img: t,
            uv_left: [l.x, l.y],
            uv_right: [r.x, r.y],
        })
    }

    /// Appends every hand camera's exact image of the ball at `t` with the
    /// tool at `world_from_tool` (cameras the ball is at least 2 cm in
    /// front of, inside the image). Does not allocate beyond `out`'s room.
    pub fn hand(&self, t: f64, world_from_tool: &Iso3, out: &mut Vec<HandMeasurement>) {
        let b = (world_from_tool.inverse() * Point3::from(self.ball(t))).coords;
        for (i, c) in self.hand.iter().enumerate() {
            let Some((m, tool_from_cam)) = c else {
                continue;
            };
            let x_c = (tool_from_cam.inverse() * Point3::from(b)).coords;
            if x_c.z < 0.02 {
                continue;
            }
            if let Some(uv) = m.project(&x_c).filter(|uv| m.in_image(uv, 0.0)) {
                out.push(HandMeasurement {
                    camera: i,
                    t_img: t,
                    uv: [uv.x, uv.y],
                });
            }
        }
    }

    /// A ready pose: the palm at the aim point facing the throw, by the
    /// controller's IK from the rig's home joints.
    pub fn ready(rig: &Rig) -> JointVec {
        let mut ik = NormalIk::new(&rig.arm);
        let home = JointVec::from_fn(|i, _| rig.home_joints.get(i).copied().unwrap_or(0.0));
        let z = Vec3::new(0.6, 0.0, 0.8).normalize();
        ik.solve(&rig.arm, &Vec3::from(Self::AIM), &z, &home, 200).q
    }
}
