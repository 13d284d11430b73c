//! x
pub mod kalman;
