//! tagan (多眼, "many eyes"): calibration and configuration workbench for a
//! robot hand with many small cameras, and the catch controller that runs on
//! what it calibrates.
//!
//! One module per concept (layers and rules: `ARCHITECTURE.md`):
//! * [`geometry`]: frame conventions (read first) and rigid-body helpers;
//! * [`camera`]: lens models (Brown-Conrady, Kannala-Brandt);
//! * [`kinematics`]: URDF forward kinematics, Jacobians, inverse kinematics;
//! * [`board`]: calibration targets;
//! * [`rig`]: a robot with its cameras and targets (`rigs/*/rig.yaml`, also
//!   built into the binary);
//! * [`capture`]: capture-set manifests and image loading ([`capture::bayer`]);
//! * [`bundle`]: the calibration bundle the controller consumes, and its
//!   verdict (usable or not, and why);
//! * [`synth`]: synthetic capture sets with known truth, and
//!   [`synth::render`], honest synthetic images of boards;
//! * [`detect`]: checkerboard and ChArUco corner detection;
//! * [`pipeline`]: the capture-set steps the CLI, demo and window share;
//! * [`calibrate`]: all estimation: intrinsic, stereo and whole-rig
//!   (kinematic) calibration, with its solver ([`calibrate::solver`],
//!   Levenberg-Marquardt on argmin over block normal equations) and the
//!   closed-form and refined board and hand-eye poses ([`calibrate::pnp`],
//!   [`calibrate::handeye`]);
//! * [`validation`], [`diff`], [`report`], [`plot`]: what a bundle is worth;
//! * [`rig_scene`]: the rig in 3-D at given joint angles (links, camera
//!   frusta, boards) and the perspective view the window and reports draw
//!   it through;
//! * [`export`]: results out (OpenCV, ROS `camera_info`, Kalibr, URDF,
//!   JSON) and lenses in (OpenCV, ROS);
//! * [`controller`]: the 1 kHz catch controller (bundle, rig, camera and
//!   kinematics only);
//! * [`sim`]: simulated throws against the true calibration;
//! * [`workbench`]: the egui window (`tagan gui`, cargo feature `gui`);
//! * `testdata` (test-only, not in the library): where tests and benches
//!   find real data, and their shared fixtures; integration tests and
//!   benches name it `tagan_runtime::testdata` (its cargo feature
//!   `testdata` is on only through the dev-dependencies), the unit tests
//!   `crate::testdata`.

// The runtime half, under the same paths as before the split.
#[cfg(unix)]
pub use tagan_runtime::realtime;
pub use tagan_runtime::{
    board, bundle, camera, controller, fsutil, geometry, kinematics, rig, yaml,
};
// The unit tests' data paths and fixtures (never in the library).
#[cfg(test)]
use tagan_runtime::testdata;
pub mod calibrate;
pub mod capture;
pub mod detect;
pub mod diff;
pub mod export;
pub mod live;
pub mod pipeline;
pub mod plot;
pub mod projection_uncertainty;
pub mod report;
pub mod rig_scene;
pub mod sim;
pub mod synth;
pub mod validation;
#[cfg(feature = "gui")]
pub mod workbench;
