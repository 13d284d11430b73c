//! `tagan rig new`: a rig folder (a documented rig.yaml and a copy of the
//! URDF) scaffolded from a URDF, written whole or not at all.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};

use tagan::rig::{
    HandCameraOption, NominalCamera, Rig, ScaffoldOptions, StereoCameraOption, check_rig_name,
};

/// Arguments of `tagan rig new`.
#[derive(clap::Args)]
pub struct NewArgs {
    /// The robot's URDF (copied into --out).
    #[arg(long)]
    pub urdf: PathBuf,
    /// The URDF link that is the world frame.
    #[arg(long)]
    pub base: String,
    /// The tool link (the hand cameras move with it).
    #[arg(long)]
    pub tool: String,
    /// A hand camera: NAME=LINK[:WxH[:FOV_DEG[:RATE_HZ]]] (repeatable); LINK below the tool.
    #[arg(long = "camera")]
    pub cameras: Vec<String>,
    /// An external camera: NAME=x,y,z,qx,qy,qz,qw, its world_from_cam (repeatable).
    #[arg(long = "stereo")]
    pub stereo: Vec<String>,
    /// Image size of every camera without its own, WxH.
    #[arg(long, default_value = "640x480")]
    pub resolution: String,
    /// Horizontal field of view (deg) of the nominal pinhole lenses.
    #[arg(long, default_value_t = 90.0)]
    pub fov_deg: f64,
    /// Frame rate (Hz).
    #[arg(long, default_value_t = 60.0)]
    pub rate_hz: f64,
    /// Rig name (default: the --out folder's name).
    #[arg(long)]
    pub name: Option<String>,
    /// The rig folder to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace a non-empty --out.
    #[arg(long)]
    pub force: bool,
}

fn options(args: &NewArgs) -> Result<ScaffoldOptions> {
    let nominal = NominalCamera {
        resolution: NominalCamera::parse_resolution(&args.resolution)?,
        fov_deg: args.fov_deg,
        rate_hz: args.rate_hz,
    };
    nominal.validate("--fov-deg / --rate-hz")?;
    let name = match &args.name {
        Some(n) => {
            check_rig_name(n).map_err(|m| anyhow!("--name: {m}"))?;
            n.clone()
        }
        None => {
            let n = args
                .out
                .file_name()
                .and_then(|n| n.to_str())
                .context("--out has no folder name: give --name")?;
            check_rig_name(n)
                .map_err(|m| anyhow!("--out {}: {m} (give --name)", args.out.display()))?;
            n.to_string()
        }
    };
    let urdf_file = args
        .urdf
        .file_name()
        .and_then(|n| n.to_str())
        .map(str::to_string)
        .context("--urdf has no file name")?;
    Ok(ScaffoldOptions {
        name,
        urdf_file,
        base_link: args.base.clone(),
        tool_link: args.tool.clone(),
        hand: args
            .cameras
            .iter()
            .map(|c| HandCameraOption::parse(c, nominal))
            .collect::<Result<_, _>>()?,
        stereo: args
            .stereo
            .iter()
            .map(|c| StereoCameraOption::parse(c, nominal))
            .collect::<Result<_, _>>()?,
    })
}

/// `--out` may be written: absent, an empty folder, or `--force`.
fn check_out(out: &Path, force: bool) -> Result<()> {
    if !out.exists() {
        return Ok(());
    }
    if !out.is_dir() {
        bail!("--out {}: exists and is not a folder", out.display());
    }
    let empty = std::fs::read_dir(out)
        .with_context(|| format!("--out {}", out.display()))?
        .next()
        .is_none();
    if !empty && !force {
        bail!(
            "--out {}: the folder is not empty (give --force to replace it)",
            out.display()
        );
    }
    Ok(())
}

/// Scaffolds, writes into a temporary folder beside --out, loads it back
/// (every rig validation) and only then puts it in place.
pub fn run(args: &NewArgs) -> Result<()> {
    let opts = options(args)?;
    check_out(&args.out, args.force)?;
    let urdf = std::fs::read_to_string(&args.urdf)
        .with_context(|| format!("--urdf {}", args.urdf.display()))?;
    let spec = tagan::rig::scaffold(&urdf, &opts)?;
    let parent = match args.out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).with_context(|| format!("creating {}", parent.display()))?;
    let tmp = parent.join(format!(".{}.tagan-new-{}", opts.name, std::process::id()));
    let result = write_and_swap(&tmp, &args.out, &spec, &opts.urdf_file, &urdf);
    if tmp.exists() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    let rig = result?;
    println!(
        "wrote {}: rig `{}`, {} arm joints, {} cameras, {} targets (hash {}); check it with `tagan rig check --rig {}`",
        args.out.join("rig.yaml").display(),
        rig.name,
        rig.arm.dof(),
        rig.cameras.len(),
        rig.targets.len(),
        &rig.hash[..12],
        args.out.display()
    );
    Ok(())
}

fn write_and_swap(
    tmp: &Path,
    out: &Path,
    spec: &tagan::rig::RigFile,
    urdf_file: &str,
    urdf: &str,
) -> Result<Rig> {
    std::fs::create_dir_all(tmp).with_context(|| format!("creating {}", tmp.display()))?;
    tagan::fsutil::write_atomic(&tmp.join("rig.yaml"), spec.to_documented_yaml().as_bytes())?;
    tagan::fsutil::write_atomic(&tmp.join(urdf_file), urdf.as_bytes())?;
    let rig = Rig::load(tmp).context("the scaffolded rig does not load (a bug: please report)")?;
    if out.exists() {
        std::fs::remove_dir_all(out)
            .with_context(|| format!("removing the old {}", out.display()))?;
    }
    std::fs::rename(tmp, out).with_context(|| format!("moving the rig into {}", out.display()))?;
    Ok(rig)
}
