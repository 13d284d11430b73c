//! The bundle as JSON: `bundle.json`, the bundle's own schema (every field
//! of [`crate::bundle::Bundle`], the same keys as its YAML), restricted to
//! the exported cameras and the stereo pairs among them. An unsolved camera
//! (with `--include-unsolved`) keeps its `"status": "unsolved"`.

use super::{ExportError, ExportFile, ExportInput};

/// The files of a JSON export.
pub fn files(input: &ExportInput) -> Result<Vec<ExportFile>, ExportError> {
    let mut bundle = input.bundle.clone();
    let chosen = |n: &str| input.cameras.iter().any(|c| c.name == n);
    bundle.cameras.retain(|c| chosen(&c.name));
    bundle
        .stereo
        .retain(|s| chosen(&s.left) && chosen(&s.right));
    let text = serde_json::to_string_pretty(&bundle).map_err(|e| ExportError::Bundle {
        field: "(whole bundle)".into(),
        message: e.to_string(),
    })?;
    Ok(vec![ExportFile {
        name: "bundle.json".into(),
        text: text + "\n",
    }])
}
