//! The controller's settings file (`controller.yaml`): a preset and any
//! subset of the fields of [`ControllerConfig`], which replace the
//! preset's; loaded, checked (every error names the file, the field and
//! its line) and written back as a fresh documented file.
//!
//! ```yaml
//! preset: paper          # default | paper | easy
//! servo: false
//! offset:
//!   max_total_rad: 0.5
//! ```
//!
//! Comments are not kept: [`ControllerConfig::to_documented_yaml`] writes
//! every field with its doc comment (from the structs' own doc comments,
//! [`super::settings`]) and its value, grouped by section.

use std::path::Path;
use std::str::FromStr;

use super::ControllerError;
use super::config::{
    ControllerConfig, ControllerConfigPatch, NO_HAND_CAMERAS, check_against_bundle, check_config,
    check_values, field_rules,
};
use super::kalman::NOMINAL_BALL_DRAG_PER_M;
use super::keylines::{KeyLines, value_on};
use super::settings::{Entry, Section, Setting, plain_doc};
use crate::bundle::Bundle;
use crate::rig::{Rig, RigOrigin};

/// A named starting point of the settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerPreset {
    /// [`ControllerConfig::default`]: a live filter without drag, the palm
    /// facing the ball.
    #[default]
    Default,
    /// The paper's experiment (sec. 5): a gravity-only filter frozen once
    /// it converges, the palm facing up.
    Paper,
    /// The short throw into a waiting palm: a live filter told the nominal
    /// ball's drag ([`NOMINAL_BALL_DRAG_PER_M`]), the palm facing the ball.
    Easy,
}

impl ControllerPreset {
    /// Every preset.
    pub const ALL: [ControllerPreset; 3] = [Self::Default, Self::Paper, Self::Easy];

    /// Its name in a file and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Default => "default",
            Self::Paper => "paper",
            Self::Easy => "easy",
        }
    }

    /// One line on what it is.
    pub fn summary(self) -> &'static str {
        match self {
            Self::Default => "live filter without drag, palm facing the ball",
            Self::Paper => {
                "the paper's experiment: gravity-only filter frozen once converged, palm up"
            }
            Self::Easy => {
                "short throw: live filter told the nominal ball's drag, palm facing the ball"
            }
        }
    }

    /// Its settings.
    pub fn config(self) -> ControllerConfig {
        let mut c = ControllerConfig::default();
        match self {
            Self::Default => {}
            Self::Paper => {
                c.filter.model.drag_per_m = 0.0;
                c.freeze_filter_after_convergence = true;
                c.face_ball = 0.0;
            }
            Self::Easy => {
                c.filter.model.drag_per_m = NOMINAL_BALL_DRAG_PER_M;
                c.face_ball = 1.0;
            }
        }
        c
    }
}

impl std::fmt::Display for ControllerPreset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ControllerPreset {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| format!("unknown preset `{s}` (one of default, paper, easy)"))
    }
}

/// Errors of a settings file: each one line naming the file, the field and
/// its line (when the field is written in the file).
#[derive(Debug, thiserror::Error)]
pub enum ControllerFileError {
    /// The file cannot be read.
    #[error("{file}: cannot read: {source}")]
    Read {
        /// The file.
        file: String,
        /// Why.
        source: std::io::Error,
    },
    /// YAML syntax, a wrong type or an unknown field (the parser's message).
    #[error("{}: {}{message}", at(.file, *.line), .field.as_ref().map(|f| format!("{f}: ")).unwrap_or_default())]
    Parse {
        /// The file.
        file: String,
        /// The line (1-based), if known.
        line: Option<usize>,
        /// The field written on that line, if any.
        field: Option<String>,
        /// What is wrong.
        message: String,
    },
    /// A value out of range (NaN, a negative limit ...).
    #[error("{}: {field} = {value} is out of range (must be {rule})", at(.file, *.line))]
    Range {
        /// The file.
        file: String,
        /// The line of the field, if the file writes it.
        line: Option<usize>,
        /// The field's path, e.g. `offset.max_total_rad`.
        field: String,
        /// Its value.
        value: f64,
        /// The rule it breaks.
        rule: &'static str,
    },
    /// A field's value that is not usable as a whole (an empty hand camera
    /// list).
    #[error("{}: {field}: {message}", at(.file, *.line))]
    Invalid {
        /// The file.
        file: String,
        /// The line of the field, if the file writes it.
        line: Option<usize>,
        /// The field's path.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A hand camera the rig or the bundle cannot serve, or one listed
    /// twice.
    #[error("{}: hand_cameras: `{camera}` {problem}", at(.file, *.line))]
    Camera {
        /// The file.
        file: String,
        /// The line of the camera's name, if known.
        line: Option<usize>,
        /// The name given.
        camera: String,
        /// What is wrong with it.
        problem: String,
    },
}

/// `file:line`, or `file` without a line.
fn at(file: &str, line: Option<usize>) -> String {
    match line {
        Some(l) => format!("{file}:{l}"),
        None => file.to_string(),
    }
}

/// A loaded settings file: its preset and the effective settings.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerFile {
    /// The file's name as given (errors start with it).
    pub name: String,
    /// The preset it starts from.
    pub preset: ControllerPreset,
    /// The preset with the file's fields laid over it, checked for range.
    pub config: ControllerConfig,
    lines: KeyLines,
}

/// The settings file's name in a rig folder, next to `rig.yaml`.
pub const CONTROLLER_FILE: &str = "controller.yaml";

impl ControllerFile {
    /// Settings not read from a file (e.g. edited in the window): `name`
    /// heads its errors; no field has a line.
    pub fn new(name: &str, preset: ControllerPreset, config: ControllerConfig) -> ControllerFile {
        ControllerFile {
            name: name.to_string(),
            preset,
            config,
            lines: KeyLines::default(),
        }
    }

    /// `controller.yaml` in the rig's folder, if there is one (bundled
    /// rigs have none).
    pub fn beside(rig: &Rig) -> Option<std::path::PathBuf> {
        match &rig.origin {
            RigOrigin::Dir(d) => Some(d.join(CONTROLLER_FILE)).filter(|p| p.is_file()),
            RigOrigin::Bundled(_) | RigOrigin::Memory(_) => None,
        }
    }

    /// Reads and checks a settings file (ranges; the cameras need
    /// [`ControllerFile::check`]).
    pub fn load(path: &Path) -> Result<ControllerFile, ControllerFileError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ControllerFileError::Read {
            file: name.clone(),
            source,
        })?;
        Self::from_yaml_str(&text, &name)
    }

    /// Parses and checks settings text; `name` is the file's name in errors.
    pub fn from_yaml_str(text: &str, name: &str) -> Result<ControllerFile, ControllerFileError> {
        let lines = KeyLines::of(text);
        let patch: ControllerConfigPatch = if KeyLines::is_blank(text) {
            ControllerConfigPatch::default()
        } else {
            serde_saphyr::from_str(text).map_err(|e| parse_error(name, text, &lines, &e))?
        };
        let preset = patch.preset.unwrap_or_default();
        let mut config = preset.config();
        config.apply(patch);
        let file = ControllerFile {
            name: name.to_string(),
            preset,
            config,
            lines,
        };
        check_values(&file.config).map_err(|e| file.located(e))?;
        Ok(file)
    }

    /// Checks the selected hand cameras: the rig's hand cameras, and, with
    /// a bundle, in it and solved.
    pub fn check(&self, rig: &Rig, bundle: Option<&Bundle>) -> Result<(), ControllerFileError> {
        check_config(rig, &self.config).map_err(|e| self.located(e))?;
        if let Some(b) = bundle {
            check_against_bundle(b, &self.config).map_err(|e| self.located(e))?;
        }
        Ok(())
    }

    /// The line a field is written on (`offset.max_total_rad`), if it is.
    pub fn line_of(&self, field: &str) -> Option<usize> {
        self.lines.line_of(field)
    }

    /// A controller error as this file's, with the field's line.
    fn located(&self, e: ControllerError) -> ControllerFileError {
        let file = self.name.clone();
        let camera_line = |camera: &str| {
            let i = self
                .config
                .hand_cameras
                .iter()
                .flatten()
                .position(|n| n == camera);
            self.line_of(&format!("hand_cameras[{}]", i.unwrap_or(0)))
        };
        match e {
            ControllerError::Config { field, value, rule } => ControllerFileError::Range {
                line: self.line_of(field),
                file,
                field: field.to_string(),
                value,
                rule,
            },
            ControllerError::UnknownHandCamera { rig, camera } => ControllerFileError::Camera {
                line: camera_line(&camera),
                file,
                camera,
                problem: format!("is not a hand camera of rig {rig}"),
            },
            ControllerError::RepeatedHandCamera { camera, index } => ControllerFileError::Camera {
                line: self.line_of(&format!("hand_cameras[{index}]")),
                file,
                camera,
                problem: "is listed twice".into(),
            },
            ControllerError::NoHandCameras => ControllerFileError::Invalid {
                line: self.line_of("hand_cameras"),
                file,
                field: "hand_cameras".into(),
                message: NO_HAND_CAMERAS.into(),
            },
            ControllerError::HandCameraNotUsable {
                camera, problem, ..
            } => ControllerFileError::Camera {
                line: camera_line(&camera),
                file,
                camera,
                problem: problem.to_string(),
            },
            other => ControllerFileError::Parse {
                file,
                line: None,
                field: None,
                message: other.to_string(),
            },
        }
    }
}

/// The parser's error as one line naming the field written where it
/// points (and, for a value of the wrong type, the value).
fn parse_error(
    name: &str,
    text: &str,
    lines: &KeyLines,
    e: &serde_saphyr::Error,
) -> ControllerFileError {
    let line = e.location().map(|l| l.line() as usize).filter(|l| *l > 0);
    let full = e.without_snippet().to_string();
    let first = full.lines().next().unwrap_or_default();
    let mut message = match first.rfind(" at line ") {
        Some(i) => first[..i].to_string(),
        None => first.to_string(),
    }
    .replace("expected a matrix array", "expected [x, y, z]")
    .replace(
        "expected mapping start",
        "expected a section (its fields indented below it)",
    );
    if message.starts_with("invalid ")
        && let Some(v) = line.and_then(|l| value_on(text, l))
    {
        message.push_str(&format!(" (written: {v})"));
    }
    ControllerFileError::Parse {
        file: name.to_string(),
        line,
        field: line.and_then(|l| lines.path_at(l)).map(str::to_string),
        message,
    }
}

/// One field that differs between two settings.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct FieldChange {
    /// The field's path, e.g. `offset.max_total_rad`.
    pub path: String,
    /// Its value in the first (as YAML).
    pub from: String,
    /// Its value in the second (as YAML).
    pub to: String,
}

impl ControllerConfig {
    /// Every field's path and value (as YAML), in declaration order.
    pub fn values(&self) -> Vec<(String, String)> {
        let mut out = Vec::new();
        flatten(self, "", &mut out);
        out
    }

    /// Every field's path and doc comment (plain text), in declaration
    /// order: what an editor shows beside a field.
    pub fn field_docs(&self) -> Vec<(String, String)> {
        let mut out = Vec::new();
        flatten_docs(self, "", &mut out);
        out
    }

    /// The fields whose values differ from `other`'s.
    pub fn diff(&self, other: &ControllerConfig) -> Vec<FieldChange> {
        self.values()
            .into_iter()
            .zip(other.values())
            .filter(|(a, b)| a.1 != b.1)
            .map(|((path, from), (_, to))| FieldChange { path, from, to })
            .collect()
    }

    /// A settings file of every field with its doc comment, grouped by
    /// section with a header comment each, starting from `preset`: it
    /// loads back equal ([`ControllerFile::from_yaml_str`]).
    pub fn to_documented_yaml(&self, preset: ControllerPreset) -> String {
        let mut out = file_header(preset);
        write_section(&mut out, self, "", 0, Some(&field_rules()));
        out
    }

    /// The same file without comments.
    pub fn to_yaml(&self, preset: ControllerPreset) -> String {
        let mut out = format!("preset: {preset}\n");
        write_section(&mut out, self, "", 0, None);
        out
    }
}

/// Every leaf of a section as (path, its doc comment as plain text).
fn flatten_docs(section: &dyn Section, prefix: &str, out: &mut Vec<(String, String)>) {
    for f in section.fields() {
        let path = format!("{prefix}{}", f.name);
        match f.entry {
            Entry::Value(_) => out.push((path, plain_doc(f.doc).join(" "))),
            Entry::Section(s) => flatten_docs(s, &format!("{path}."), out),
        }
    }
}

/// Every leaf of a section as (path, YAML value).
fn flatten(section: &dyn Section, prefix: &str, out: &mut Vec<(String, String)>) {
    for f in section.fields() {
        let path = format!("{prefix}{}", f.name);
        match f.entry {
            Entry::Value(v) => out.push((path, v)),
            Entry::Section(s) => flatten(s, &format!("{path}."), out),
        }
    }
}

/// The documented file's opening comment and preset.
fn file_header(preset: ControllerPreset) -> String {
    let mut out = String::from(
        "# The catch controller's settings (controller.yaml), written by tagan.\n\
         # Every field is optional: a field not given takes the preset's value.\n\
         # tagan does not keep comments: it writes fresh documented files like this one.\n\
         #\n\
         # preset: what the fields are laid over, one of\n",
    );
    for p in ControllerPreset::ALL {
        out.push_str(&format!("#   {:<8} {}\n", p.name(), p.summary()));
    }
    out.push_str(&format!("preset: {preset}\n"));
    out
}

/// The numeric fields' rules, by path.
type Rules = [(&'static str, &'static str)];

/// Writes a section: its values first (each after its doc comment and,
/// for a number, its rule), then its nested sections, each after a header
/// comment. `docs`: the rules, or `None` for no comments at all.
fn write_section(
    out: &mut String,
    section: &dyn Section,
    prefix: &str,
    indent: usize,
    docs: Option<&Rules>,
) {
    let pad = " ".repeat(indent);
    let fields = section.fields();
    if docs.is_some() && indent == 0 {
        out.push_str("\n# ==== the controller ====\n");
        comment(out, &pad, section.doc());
    }
    for f in fields.iter() {
        if let Entry::Value(v) = &f.entry {
            if let Some(rules) = docs {
                comment(out, &pad, f.doc);
                let path = format!("{prefix}{}", f.name);
                let indexed = format!("{path}[0]");
                if let Some((_, rule)) = rules.iter().find(|(p, _)| *p == path || *p == indexed) {
                    out.push_str(&format!("{pad}# (must be {rule})\n"));
                }
            }
            out.push_str(&format!("{pad}{}: {v}\n", f.name));
        }
    }
    for f in fields.iter() {
        if let Entry::Section(s) = &f.entry {
            let path = format!("{prefix}{}", f.name);
            if docs.is_some() {
                out.push_str(&format!("\n{pad}# ==== {path} ====\n"));
                comment(out, &pad, f.doc);
            }
            out.push_str(&format!("{pad}{}:\n", f.name));
            write_section(out, *s, &format!("{path}."), indent + 2, docs);
        }
    }
}

/// Doc text as `# ` lines at `pad`.
fn comment(out: &mut String, pad: &str, doc: &str) {
    for line in plain_doc(doc) {
        out.push_str(&format!("{pad}# {line}\n"));
    }
}
