//! `tagan config`: the controller's settings file (`controller.yaml`):
//! a documented example, a check, the effective values, a diff; and the
//! `--controller FILE` of `catch`, `demo` and `gui`.

use std::path::{Path, PathBuf};

use anyhow::Result;

use tagan::bundle::Bundle;
use tagan::controller::{ControllerFile, ControllerPreset};
use tagan::rig::Rig;

/// Arguments of `tagan config`.
#[derive(clap::Args)]
pub struct ConfigArgs {
    /// What to do.
    #[command(subcommand)]
    pub command: ConfigCommand,
}

/// The `tagan config` subcommands.
#[derive(clap::Subcommand)]
pub enum ConfigCommand {
    /// Print a controller.yaml with every field, its comment and the
    /// preset's value (comments are not kept in files tagan reads: it
    /// writes fresh documented ones).
    Example {
        /// The preset the values are: default, paper or easy.
        #[arg(long, default_value = "default")]
        preset: ControllerPreset,
    },
    /// Check a settings file: types, unknown fields, ranges, and with
    /// --rig (and --bundle) the hand cameras. Exit 1 with the error.
    Check {
        /// The settings file.
        file: PathBuf,
        /// Rig: a folder holding rig.yaml, or a bundled rig's name.
        #[arg(long)]
        rig: Option<PathBuf>,
        /// A bundle of the rig: the selected hand cameras must be solved in it.
        #[arg(long, requires = "rig")]
        bundle: Option<PathBuf>,
    },
    /// Print the effective settings (the preset with the file's fields),
    /// every field filled in, as YAML (or JSON).
    Show {
        /// The settings file (default: the --preset's values).
        file: Option<PathBuf>,
        /// A preset to show instead of a file.
        #[arg(long, conflicts_with = "file")]
        preset: Option<ControllerPreset>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Field by field, where two settings files' effective values differ
    /// (`path: a -> b`).
    Diff {
        /// First file.
        a: PathBuf,
        /// Second file.
        b: PathBuf,
    },
}

/// Runs `tagan config ...`.
pub fn run(args: &ConfigArgs) -> Result<()> {
    match &args.command {
        ConfigCommand::Example { preset } => {
            print!("{}", preset.config().to_documented_yaml(*preset));
            Ok(())
        }
        ConfigCommand::Check { file, rig, bundle } => {
            check(file, rig.as_deref(), bundle.as_deref())
        }
        ConfigCommand::Show { file, preset, json } => show(file.as_deref(), *preset, *json),
        ConfigCommand::Diff { a, b } => diff(a, b),
    }
}

/// `config check`.
fn check(file: &Path, rig: Option<&Path>, bundle: Option<&Path>) -> Result<()> {
    let f = ControllerFile::load(file)?;
    let mut against = String::new();
    if let Some(r) = rig {
        let rig = Rig::load(r)?;
        let b = bundle.map(|p| Bundle::load(p, &rig)).transpose()?;
        f.check(&rig, b.as_ref())?;
        against = format!("; hand cameras checked against rig {}", rig.name);
        if let Some(p) = bundle {
            against.push_str(&format!(" and bundle {}", p.display()));
        }
    }
    let changed = f.config.diff(&f.preset.config()).len();
    println!(
        "{}: ok (preset {}, {changed} field(s) differ from it{against})",
        file.display(),
        f.preset
    );
    Ok(())
}

/// `config show`.
fn show(file: Option<&Path>, preset: Option<ControllerPreset>, json: bool) -> Result<()> {
    let (preset, config) = match file {
        Some(p) => {
            let f = ControllerFile::load(p)?;
            (f.preset, f.config)
        }
        None => {
            let p = preset.unwrap_or_default();
            (p, p.config())
        }
    };
    if json {
        println!("{}", serde_json::to_string_pretty(&config)?);
    } else {
        print!("{}", config.to_yaml(preset));
    }
    Ok(())
}

/// `config diff`.
fn diff(a: &Path, b: &Path) -> Result<()> {
    let (fa, fb) = (ControllerFile::load(a)?, ControllerFile::load(b)?);
    let changes = fa.config.diff(&fb.config);
    if changes.is_empty() {
        println!(
            "{} and {} are identical (the same effective settings)",
            a.display(),
            b.display()
        );
        return Ok(());
    }
    println!(
        "{} (preset {}) -> {} (preset {}): {} field(s) differ",
        a.display(),
        fa.preset,
        b.display(),
        fb.preset,
        changes.len()
    );
    for c in changes {
        println!("  {}: {} -> {}", c.path, c.from, c.to);
    }
    Ok(())
}

/// The controller's settings a command runs with: `explicit`
/// (`--controller FILE`), else the rig folder's `controller.yaml` if it has
/// one, else `None` (the scenario's preset); checked against the rig and
/// the bundle. With the note to print on where they came from.
pub fn settings_for(
    explicit: Option<&Path>,
    rig: &Rig,
    bundle: Option<&Bundle>,
) -> Result<Option<(ControllerFile, String)>> {
    let (path, how) = match (explicit, ControllerFile::beside(rig)) {
        (Some(p), _) => (p.to_path_buf(), "--controller"),
        (None, Some(p)) => (p, "found beside the rig's rig.yaml"),
        (None, None) => return Ok(None),
    };
    let file = ControllerFile::load(&path)?;
    file.check(rig, bundle)?;
    let note = format!(
        "controller settings: {} ({how}; preset {})",
        path.display(),
        file.preset
    );
    Ok(Some((file, note)))
}
