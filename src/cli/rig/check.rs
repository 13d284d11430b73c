//! `tagan rig check`: the rig's checks, one line each; exit 1 on an error.

use std::path::PathBuf;

use anyhow::{Result, bail};

use tagan::rig::{Rig, Severity};

/// Arguments of `tagan rig check`.
#[derive(clap::Args)]
pub struct CheckArgs {
    /// Rig: a folder holding rig.yaml (or the file), or a bundled rig's name.
    #[arg(long, default_value = tagan::rig::DEFAULT_RIG)]
    pub rig: PathBuf,
    /// Print JSON (`{"rig", "lines": [{severity, check, subject, message}], "errors", "warnings"}`).
    #[arg(long)]
    pub json: bool,
}

/// Loads (every load-time validation) and checks the rig.
pub fn run(args: &CheckArgs) -> Result<()> {
    let rig = Rig::load(&args.rig)?;
    let lines = rig.check();
    let count = |s: Severity| lines.iter().filter(|l| l.severity == s).count();
    let (errors, warnings) = (count(Severity::Error), count(Severity::Warning));
    if args.json {
        let v = serde_json::json!({
            "rig": rig.name, "lines": lines, "errors": errors, "warnings": warnings,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("rig {} ({})", rig.name, rig.origin);
        for l in &lines {
            let tag = match l.severity {
                Severity::Ok => "ok",
                Severity::Warning => "warning",
                Severity::Error => "error",
            };
            println!("  {tag:<7} {:<10} {}: {}", l.check, l.subject, l.message);
        }
        println!("{errors} error(s), {warnings} warning(s)");
    }
    if errors > 0 {
        bail!("rig {}: {errors} check(s) failed", rig.name);
    }
    Ok(())
}
