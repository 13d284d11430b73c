//! `tagan detect`: corners of images or of a capture set.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use tagan::board::BoardSpec;
use tagan::capture::CaptureSet;
use tagan::capture::bayer::BayerPattern;
use tagan::detect::{DetectOptions, ImageResult, detect_files, draw_overlay};

use super::calibrate::parse_board;

/// Arguments of `tagan detect`.
#[derive(clap::Args)]
pub struct DetectArgs {
    /// Checkerboard inner corners, COLSxROWS (e.g. 9x6).
    #[arg(long)]
    pub board: Option<String>,
    /// A ChArUco board instead: SQUARES_XxSQUARES_Y (e.g. 5x7), with
    /// --square, --marker and --dictionary.
    #[arg(long)]
    pub charuco: Option<String>,
    /// Square side, metres (ChArUco; checkerboards do not need it).
    #[arg(long, default_value_t = 0.025)]
    pub square: f64,
    /// ChArUco marker side, metres.
    #[arg(long, default_value_t = 0.0)]
    pub marker: f64,
    /// ChArUco dictionary.
    #[arg(long, default_value = "DICT_6X6_250")]
    pub dictionary: String,
    /// A capture set: detect every image with its camera's board.
    #[arg(long)]
    pub captures: Option<PathBuf>,
    /// Print one JSON array.
    #[arg(long)]
    pub json: bool,
    /// Stop chessboard corners at the saddle fit: no edge-model refinement
    /// (on by default; `refined` in `--json` says which refinement each
    /// corner has).
    #[arg(long)]
    pub saddle_only: bool,
    /// Write overlay PNGs (corners and ordering) here.
    #[arg(long)]
    pub overlay: Option<PathBuf>,
    /// Diagnostic: print the TRUE corners of a synthetic --captures set
    /// made from this truth bundle instead of detecting.
    #[arg(long, requires = "captures")]
    pub true_corners: Option<PathBuf>,
    /// Images.
    pub images: Vec<PathBuf>,
}

/// Detects and prints; an error if some image could not be read.
pub fn run(args: &DetectArgs) -> Result<()> {
    if let (Some(t), Some(c)) = (&args.true_corners, &args.captures) {
        return print_true_corners(c, t);
    }
    let spec = board_spec(args)?;
    let opts = DetectOptions {
        edge_model: !args.saddle_only,
        ..DetectOptions::default()
    };
    let all_read = detect_and_print(
        spec.as_ref(),
        args.captures.as_deref(),
        &args.images,
        args.json,
        args.overlay.as_deref(),
        &opts,
    )?;
    anyhow::ensure!(
        all_read,
        "some images could not be read (see the list above)"
    );
    Ok(())
}

/// The board of `--board` or `--charuco`, if one is given.
fn board_spec(args: &DetectArgs) -> Result<Option<BoardSpec>> {
    Ok(match (&args.board, &args.charuco) {
        (Some(b), None) => Some(parse_board(b, args.square)?),
        (None, Some(c)) => {
            let (x, y) = c
                .split_once(['x', 'X'])
                .with_context(|| format!("--charuco {c}: expected SQUARES_XxSQUARES_Y"))?;
            let spec = BoardSpec::Charuco {
                squares_x: x.parse().with_context(|| format!("--charuco {c}"))?,
                squares_y: y.parse().with_context(|| format!("--charuco {c}"))?,
                square_m: args.square,
                marker_m: args.marker,
                dictionary: args.dictionary.clone(),
            };
            spec.validate().with_context(|| format!("--charuco {c}"))?;
            Some(spec)
        }
        (None, None) => None,
        (Some(_), Some(_)) => bail!("give --board or --charuco, not both"),
    })
}

/// Images of one board and Bayer pattern.
type Job = (BoardSpec, Option<BayerPattern>, Vec<PathBuf>);

/// Detects and prints; returns whether every image could be read.
fn detect_and_print(
    board: Option<&BoardSpec>,
    captures: Option<&Path>,
    images: &[PathBuf],
    json: bool,
    overlay: Option<&Path>,
    opts: &DetectOptions,
) -> Result<bool> {
    let jobs = jobs_of(board, captures, images)?;
    let mut results: Vec<ImageResult> = Vec::new();
    for (b, bayer, paths) in &jobs {
        results.extend(detect_files(paths, b, *bayer, opts));
    }
    if let Some(dir) = overlay {
        write_overlays(dir, &results, &jobs)?;
    }
    let all_read = !results.iter().any(ImageResult::is_read_error);
    if json {
        let records: Vec<_> = results.iter().map(ImageResult::record).collect();
        println!("{}", serde_json::to_string_pretty(&records)?);
    } else {
        let found = results.iter().filter(|r| r.result.is_ok()).count();
        println!("{found}/{} images with a board", results.len());
        for r in &results {
            match &r.result {
                Ok(d) => println!("  {}: {} corners", r.path.display(), d.corners.len()),
                Err(e) => println!("  {}: {e}", r.path.display()),
            }
        }
    }
    Ok(all_read)
}

/// The images to detect in groups, each with its board and Bayer pattern:
/// every camera of the capture set, then the images on the command line.
fn jobs_of(
    board: Option<&BoardSpec>,
    captures: Option<&Path>,
    images: &[PathBuf],
) -> Result<Vec<Job>> {
    let mut jobs: Vec<Job> = Vec::new();
    if let Some(m) = captures {
        let set = CaptureSet::load(m)?;
        for (k, cam) in set.cameras.iter().enumerate() {
            let paths: Vec<PathBuf> = set
                .frames
                .iter()
                .filter_map(|f| f.images.get(&k).cloned())
                .collect();
            jobs.push((set.board_of(k).spec.clone(), cam.bayer, paths));
        }
    }
    if !images.is_empty() {
        let Some(b) = board else {
            bail!("give the board (--board COLSxROWS, or --charuco) for the images");
        };
        jobs.push((b.clone(), None, images.to_vec()));
    }
    if jobs.is_empty() {
        bail!("nothing to detect: give IMAGE... or --captures MANIFEST");
    }
    Ok(jobs)
}

/// Writes `DIR/STEM_overlay.png` for every image with a board (`DIR` is
/// not created when no image has one: nothing is left behind).
fn write_overlays(dir: &Path, results: &[ImageResult], jobs: &[Job]) -> Result<()> {
    if !results.iter().any(|r| r.result.is_ok()) {
        return Ok(());
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for (r, bayer) in results.iter().zip(
        jobs.iter()
            .flat_map(|(_, b, p)| std::iter::repeat_n(*b, p.len())),
    ) {
        let Ok(det) = &r.result else { continue };
        let img = tagan::capture::load_gray(&r.path, bayer)?;
        let out = dir.join(format!(
            "{}_overlay.png",
            r.path
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default()
        ));
        let mut bytes = Vec::new();
        draw_overlay(&img, det)
            .write_to(
                &mut std::io::Cursor::new(&mut bytes),
                image::ImageFormat::Png,
            )
            .with_context(|| format!("encoding {}", out.display()))?;
        tagan::fsutil::write_atomic(&out, &bytes)
            .with_context(|| format!("writing {}", out.display()))?;
    }
    Ok(())
}

/// The true corners of a synthetic capture set, in `detect --json`'s
/// format (plus `ids`): ground truth for comparing detectors.
fn print_true_corners(captures: &Path, truth: &Path) -> Result<()> {
    let set = CaptureSet::load(captures)?;
    let Some(rig_dir) = &set.rig else {
        bail!("capture set {}: names no rig", captures.display());
    };
    let rig = tagan::rig::Rig::load(rig_dir)?;
    let truth = tagan::bundle::Bundle::load(truth, &rig)?;
    let found = tagan::pipeline::true_corner_set(&rig, &set, &truth, 0.0)?;
    let records: Vec<serde_json::Value> = found
        .detections
        .values()
        .map(|v| {
            serde_json::json!({
                "image": v.label,
                "found": true,
                "corners": v.corners.iter().map(|(_, p, _)| [p.x, p.y]).collect::<Vec<_>>(),
                "ids": v.corners.iter().map(|(id, _, _)| *id).collect::<Vec<_>>(),
                "error": null,
            })
        })
        .collect();
    println!("{}", serde_json::to_string_pretty(&records)?);
    Ok(())
}
