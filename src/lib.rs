//! tagan (多眼, "many eyes"): calibration and configuration workbench for a
//! robot hand with many small cameras, and the catch controller that runs on
//! what it calibrates.
//!
//! One module per concept:
//! * [`geometry`]: frame conventions (read first) and rigid-body helpers;
//! * [`camera`]: lens models (Brown-Conrady, Kannala-Brandt);
//! * [`kinematics`]: URDF forward kinematics, Jacobians, inverse kinematics;
//! * [`board`]: calibration targets;
//! * [`rig`]: a robot with its cameras and targets (`rigs/*/rig.yaml`);
//! * [`capture`]: capture-set manifests and image loading;
//! * [`bundle`]: the calibration bundle the controller consumes;
//! * [`render`]: honest synthetic images of boards;
//! * [`synth`]: synthetic capture sets with known truth.

pub mod board;
pub mod bundle;
pub mod calibrate;
pub mod camera;
pub mod capture;
pub mod controller;
pub mod detect;
pub mod diff;
pub mod fsutil;
pub mod geometry;
pub mod handeye;
pub mod kinematics;
pub mod pipeline;
pub mod plot;
pub mod pnp;
pub mod render;
pub mod report;
pub mod rig;
pub mod sim;
pub mod solver;
pub mod synth;
pub mod validation;
