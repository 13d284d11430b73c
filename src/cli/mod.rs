//! The commands behind `main.rs`, one module per command: its clap
//! arguments struct and its `run`. Argument handling and printing only;
//! the work is the library's.

pub mod calibrate;
#[cfg(feature = "live")]
pub mod capture;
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
#[cfg(unix)]
pub mod run;
#[cfg(unix)]
pub mod sim;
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

/// Reads the bundle at `path` and loads its rig (`rig`, else the rig the
/// bundle names, resolved as `--rig` is), then validates the bundle
/// against it.
pub fn load_bundle_with_rig(
    path: &std::path::Path,
    rig: Option<&std::path::Path>,
) -> anyhow::Result<(tagan::bundle::Bundle, tagan::rig::Rig)> {
    use anyhow::Context;
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading bundle {}", path.display()))?;
    let unchecked = tagan::bundle::Bundle::from_yaml(&text, path)?;
    let rig_path = rig
        .map(std::path::Path::to_path_buf)
        .unwrap_or_else(|| std::path::PathBuf::from(&unchecked.rig.name));
    let rig = tagan::rig::Rig::load(&rig_path)?;
    let bundle = tagan::bundle::Bundle::load(path, &rig)?;
    Ok((bundle, rig))
}
