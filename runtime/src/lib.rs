//! The runtime half of tagan (多眼): what a robot process links to run the
//! catch controller on a calibration, and nothing else. No image decoding,
//! plotting, detection, solvers, threads pools or window: the compiler, not
//! a text scan, keeps them out (this crate does not depend on them). The
//! workbench crate (`tagan`) builds on it and re-exports every module under
//! the same path (`tagan::geometry` is `tagan_runtime::geometry`).
//!
//! * [`geometry`]: frame conventions (read first) and rigid-body helpers;
//! * [`camera`]: lens models (Brown-Conrady, Kannala-Brandt), Bayer layouts;
//! * [`kinematics`]: URDF forward kinematics, Jacobians, inverse kinematics;
//! * [`board`]: calibration targets;
//! * [`rig`]: a robot with its cameras and targets (`rigs/*/rig.yaml`, also
//!   built in);
//! * [`bundle`]: the calibration bundle the controller consumes, and its
//!   verdict;
//! * [`controller`]: the 1 kHz catch controller and its settings file;
//! * [`fsutil`], [`yaml`]: atomic writes, the one YAML reader;
//! * [`realtime`]: the monotonic clock, absolute-deadline sleeping,
//!   real-time scheduling, a loop's statistics;
//! * `testdata` (test-only: compiled under `cfg(test)` or the cargo
//!   feature `testdata`, which only the workspace's dev-dependencies turn
//!   on, never a release build): where tests and benches find real data,
//!   and their shared fixtures, which panic on a broken clone.

pub mod board;
pub mod bundle;
pub mod camera;
pub mod controller;
pub mod fsutil;
pub mod geometry;
pub mod kinematics;
#[cfg(unix)]
pub mod realtime;
pub mod rig;
#[cfg(any(test, feature = "testdata"))]
pub mod testdata;
pub mod yaml;
