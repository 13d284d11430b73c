//! `tagan captures import`: a capture set from a ROS 2 bag (MCAP) or a
//! folder of stamped images with a joint-state file (the work is
//! `tagan::capture::import`'s).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use tagan::capture::import::{
    FolderSource, ImportOptions, ImportReport, TopicMap, import_folder, import_mcap,
};
use tagan::rig::Rig;

/// Arguments of `tagan captures import`.
#[derive(clap::Args)]
pub struct ImportArgs {
    /// The ROS 2 bag (an .mcap file); or give --images and --joints.
    pub bag: Option<PathBuf>,
    /// An image topic and its rig camera, `TOPIC=CAMERA` (repeatable).
    #[arg(long = "topic", value_name = "TOPIC=CAMERA")]
    pub topics: Vec<String>,
    /// A `sensor_msgs/msg/JointState` topic (repeatable).
    #[arg(long = "joints-topic", value_name = "TOPIC")]
    pub joints_topics: Vec<String>,
    /// The topic map as YAML (`joints: /joint_states`, `cameras: {TOPIC: CAMERA}`).
    #[arg(long, value_name = "YAML")]
    pub map: Option<PathBuf>,
    /// A folder of images named `<camera>_<time_s>.png` (instead of a bag).
    #[arg(long, value_name = "DIR", conflicts_with = "bag")]
    pub images: Option<PathBuf>,
    /// With --images: the joint states, `time_s,<joint>,...` CSV or a JSON
    /// list of `{time_s, name, position}`.
    #[arg(long, value_name = "FILE", requires = "images")]
    pub joints: Option<PathBuf>,
    /// With --images: stamps from a CSV `image,camera,time_s` instead of
    /// the file names.
    #[arg(long, value_name = "CSV", requires = "images")]
    pub stamps: Option<PathBuf>,
    /// The rig: a folder, or a bundled rig's name.
    #[arg(long, default_value = tagan::rig::DEFAULT_RIG)]
    pub rig: PathBuf,
    /// The new capture set's folder (must not exist, or be empty).
    #[arg(long)]
    pub out: PathBuf,
    /// Longest gap between joint samples interpolated across, ms.
    #[arg(long, default_value_t = tagan::capture::DEFAULT_MAX_GAP_MS)]
    pub max_gap_ms: f64,
    /// Drop images taken while the arm moves faster than this (joint speed
    /// norm, rad/s); `inf` keeps moving frames.
    #[arg(long, value_name = "RAD_S", default_value_t = 0.05)]
    pub max_speed: f64,
    /// Keep every N-th usable frame.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub every: u64,
    /// Keep no frame closer than this to the previous one kept, s.
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    pub min_interval_s: f64,
    /// Images within this of each other form one frame, ms (default: half
    /// the shortest image period recorded).
    #[arg(long, value_name = "MS")]
    pub sync_ms: Option<f64>,
}

/// Runs the import and prints its report.
pub fn run(args: &ImportArgs) -> Result<()> {
    let opts = options(args)?;
    let rig = Rig::load(&args.rig)?;
    let bar = progress_bar();
    let mut progress = |done: u64, total: u64| {
        if total > 0 {
            bar.set_length(total);
        }
        bar.set_position(done);
    };
    let report = match (&args.bag, &args.images) {
        (Some(bag), None) => {
            let map = topic_map(args)?;
            import_mcap(bag, &map, &rig, &args.out, &opts, &mut progress)?
        }
        (None, Some(images)) => {
            let Some(joints) = &args.joints else {
                bail!("--images needs --joints (a joint-state CSV or JSON)");
            };
            let src = FolderSource {
                images: images.clone(),
                stamps: args.stamps.clone(),
                joints: joints.clone(),
            };
            import_folder(&src, &rig, &args.out, &opts, &mut progress)?
        }
        _ => bail!("give a bag (.mcap) or --images DIR --joints FILE"),
    };
    bar.finish_and_clear();
    print_report(&report);
    Ok(())
}

fn options(args: &ImportArgs) -> Result<ImportOptions> {
    let positive = |name: &str, v: f64| {
        if v > 0.0 && !v.is_nan() {
            Ok(v)
        } else {
            bail!("--{name} {v}: must be positive")
        }
    };
    if let Some(ms) = args.sync_ms {
        positive("sync-ms", ms)?;
    }
    if args.min_interval_s.is_nan() || args.min_interval_s < 0.0 {
        bail!(
            "--min-interval-s {}: must be 0 or more",
            args.min_interval_s
        );
    }
    Ok(ImportOptions {
        max_gap_ms: positive("max-gap-ms", args.max_gap_ms)?,
        max_speed_rad_s: positive("max-speed", args.max_speed)?,
        every: args.every as usize,
        min_interval_s: args.min_interval_s,
        sync_ms: args.sync_ms,
    })
}

/// The map from --map, with --topic / --joints-topic added; a topic given
/// two different cameras is refused naming both (no last one wins).
fn topic_map(args: &ImportArgs) -> Result<TopicMap> {
    let mut map = match &args.map {
        Some(p) => TopicMap::read(p)?,
        None => TopicMap::default(),
    };
    // The --topic that mapped each topic so far (the others are --map's).
    let mut by: std::collections::BTreeMap<&str, &str> = std::collections::BTreeMap::new();
    for t in &args.topics {
        let (topic, camera) = t
            .rsplit_once('=')
            .with_context(|| format!("--topic {t}: give TOPIC=CAMERA"))?;
        if let Some(before) = map.cameras.insert(topic.into(), camera.into())
            && before != camera
        {
            let source = match (by.get(topic), &args.map) {
                (Some(flag), _) => format!("--topic {flag}"),
                (None, Some(p)) => format!("--map {}", p.display()),
                (None, None) => "--map".into(),
            };
            bail!(
                "--topic {t}: topic `{topic}` is already mapped to camera `{before}` (by {source}): give each topic one camera"
            );
        }
        by.insert(topic, t);
    }
    map.joints.extend(args.joints_topics.iter().cloned());
    if map.cameras.is_empty() || map.joints.is_empty() {
        bail!(
            "name the image topics (--topic TOPIC=CAMERA) and the joint states (--joints-topic TOPIC), or give --map"
        );
    }
    Ok(map)
}

/// A bar on stderr, hidden when stdout is not a terminal.
fn progress_bar() -> indicatif::ProgressBar {
    if !std::io::stdout().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(0);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} messages {elapsed}")
    {
        bar.set_style(style);
    }
    bar
}

fn print_report(r: &ImportReport) {
    let dir = r.manifest.parent().unwrap_or(Path::new("."));
    println!(
        "imported {} frames ({} images of {} read; {} joint samples) into {}",
        r.frames,
        r.images,
        r.images_read,
        r.joint_samples,
        dir.display()
    );
    for (cam, n) in &r.images_per_camera {
        println!("  {cam:<16} {n:>4} images");
    }
    println!(
        "  frames: images within {:.3} ms of each other",
        r.sync_s * 1e3
    );
    for n in &r.notes {
        println!("  note: {n}");
    }
    for d in &r.dropped {
        println!(
            "  dropped {:.4} s [{}]: {}",
            d.time_s,
            d.cameras.join(", "),
            d.reason
        );
    }
    println!(
        "  {} dropped, {} thinned out (--every / --min-interval-s)",
        r.dropped.len(),
        r.thinned
    );
}
