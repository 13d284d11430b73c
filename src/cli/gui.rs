//! `tagan gui`: the workbench window (cargo feature `gui`).

use std::path::PathBuf;

use anyhow::Result;

/// Arguments of `tagan gui`.
#[derive(clap::Args)]
pub struct GuiArgs {
    /// Rig: a folder holding rig.yaml, or a bundled rig's name (chiba-mvhand, franka-panda).
    #[arg(long, default_value = tagan::rig::DEFAULT_RIG)]
    pub rig: PathBuf,
    /// Capture-set manifest (captures.yaml).
    #[arg(long)]
    pub captures: Option<PathBuf>,
    /// Calibration bundle to start from (else the rig's nominal values).
    #[arg(long)]
    pub bundle: Option<PathBuf>,
    /// The controller's settings for the Catch tab (else the rig folder's
    /// controller.yaml, if it has one; else the tab's scenario preset).
    #[arg(long)]
    pub controller: Option<PathBuf>,
    /// Load what the window would load, print what was loaded and every
    /// load error, and exit (1 on an error) without opening a window.
    #[arg(long)]
    pub check: bool,
    /// Open the Capture tab capturing from this camera's GStreamer source
    /// (`NAME=SOURCE`, repeatable; feature `live`).
    #[cfg(feature = "live")]
    #[arg(long = "camera", value_name = "NAME=SOURCE")]
    pub cameras: Vec<String>,
    /// With --camera: where the kept views go.
    #[cfg(feature = "live")]
    #[arg(long, default_value = "views")]
    pub capture_out: PathBuf,
}

/// Opens the window with the given files loaded; their load errors show in
/// the window, only a window that cannot open is an error here.
pub fn run(args: &GuiArgs) -> Result<()> {
    if args.check {
        return check(args);
    }
    #[cfg(feature = "live")]
    if !args.cameras.is_empty() {
        let sources = args
            .cameras
            .iter()
            .map(|c| {
                c.split_once('=')
                    .map(|(n, f)| (n.to_string(), f.to_string()))
                    .ok_or_else(|| anyhow::anyhow!("--camera {c:?}: give NAME=SOURCE"))
            })
            .collect::<Result<Vec<_>>>()?;
        return Ok(tagan::workbench::run_gui_capturing(
            Some(args.rig.clone()),
            sources,
            args.capture_out.clone(),
        )?);
    }
    Ok(tagan::workbench::run_gui(
        Some(args.rig.clone()),
        args.captures.clone(),
        args.bundle.clone(),
        args.controller.clone(),
    )?)
}

/// `tagan gui --check`: the window's loads without the window.
fn check(args: &GuiArgs) -> Result<()> {
    let wb = tagan::workbench::workbench_for(
        Some(args.rig.clone()),
        args.captures.clone(),
        args.bundle.clone(),
        args.controller.clone(),
    );
    for line in wb.loaded_summary() {
        println!("{line}");
    }
    let errors = wb.load_errors();
    if errors.is_empty() {
        println!("the window would open with no load error");
        return Ok(());
    }
    for e in errors {
        eprintln!("error: {e}");
    }
    anyhow::bail!("{} load error(s): the window would show them", errors.len())
}
