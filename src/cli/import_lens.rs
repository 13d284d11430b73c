//! `tagan import-lens`: a lens from an OpenCV or ROS file, printed, or
//! written into a rig as a camera's nominal lens.

use std::path::PathBuf;

use anyhow::{Result, bail};

use tagan::camera::LensModel;
use tagan::export::{LensFormat, read_lens_file, rig_with_lens, write_rig};
use tagan::rig::Rig;

/// Arguments of `tagan import-lens`.
#[derive(clap::Args)]
pub struct ImportLensArgs {
    /// The file's format.
    #[arg(long, value_enum)]
    pub format: LensFormat,
    /// The OpenCV FileStorage YAML or ROS camera_info YAML.
    pub file: PathBuf,
    /// The lens model, when the file cannot say (an OpenCV file with 4
    /// coefficients and no distortion_model), or to change a rig camera's
    /// model (refused otherwise); must agree with the file's model.
    #[arg(long, value_enum)]
    pub model: Option<LensModel>,
    /// The rig camera it is for (default: the file's camera_name).
    #[arg(long)]
    pub camera: Option<String>,
    /// A rig folder: check the lens against the rig's camera.
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Write the lens into the rig's rig.yaml (atomically; the file is
    /// rewritten in tagan's documented layout, its comments replaced).
    #[arg(long, requires = "rig")]
    pub write: bool,
}

/// `tagan import-lens --format F FILE [--model M] [--camera C] [--rig DIR
/// --write]`.
pub fn run(args: &ImportLensArgs) -> Result<()> {
    let imported = read_lens_file(&args.file, args.format, args.model)?;
    let l = &imported.lens;
    let size = imported
        .resolution
        .map(|[w, h]| format!("{w}x{h}"))
        .unwrap_or_else(|| "no image size".into());
    println!(
        "{}: {} lens for {}, camera {}",
        args.file.display(),
        l.model,
        size,
        imported.camera_name.as_deref().unwrap_or("(unnamed)")
    );
    // As a camera's line in rig.yaml.
    let d: Vec<String> = l.distortion.iter().map(|v| format!("{v:?}")).collect();
    println!(
        "lens: {{model: {}, fx: {:?}, fy: {:?}, cx: {:?}, cy: {:?}, distortion: [{}]}}",
        l.model,
        l.fx,
        l.fy,
        l.cx,
        l.cy,
        d.join(", ")
    );
    let Some(rig_path) = &args.rig else {
        return Ok(());
    };
    let camera = match (&args.camera, &imported.camera_name) {
        (Some(c), _) | (None, Some(c)) => c.clone(),
        (None, None) => bail!(
            "{}: the file names no camera: give --camera",
            args.file.display()
        ),
    };
    let rig = Rig::load(rig_path)?;
    let new = rig_with_lens(&rig, &camera, &imported, args.model)?;
    if let (Some(was), Some(now)) = (rig.camera(&camera), new.camera(&camera))
        && was.model.lens != now.model.lens
    {
        println!(
            "changes the lens model of `{camera}` from {} to {} (--model)",
            was.model.lens, now.model.lens
        );
    }
    if args.write {
        let path = write_rig(&new)?;
        println!(
            "wrote the nominal lens of `{camera}` into {}",
            path.display()
        );
    } else {
        println!("fits rig camera `{camera}` (pass --write to write it into the rig)");
    }
    Ok(())
}
