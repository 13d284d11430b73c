//! The command implementations behind `main.rs`: argument handling and
//! printing only; the work is the library's.

pub mod calibrate;
pub mod catch;
pub mod corners;
pub mod demo;
pub mod detect;
pub mod validate;
