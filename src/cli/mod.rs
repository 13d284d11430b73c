//! The commands behind `main.rs`, one module per command: its clap
//! arguments struct and its `run`. Argument handling and printing only;
//! the work is the library's.

pub mod calibrate;
pub mod captures;
pub mod catch;
pub mod config;
pub mod corners;
pub mod demo;
pub mod detect;
pub mod diff;
pub mod export;
#[cfg(feature = "gui")]
pub mod gui;
pub mod import_lens;
pub mod plan;
pub mod rig;
pub mod synth;
#[cfg(test)]
mod tests;
pub mod uncertainty;
pub mod validate;
pub mod values;

/// A verdict in `--json` output: `{"usable": bool, "shortfalls": [...]}`.
pub fn verdict_json(v: &tagan::bundle::Verdict) -> serde_json::Value {
    serde_json::json!({"usable": v.is_usable(), "shortfalls": v.shortfalls})
}
