//! Detection over a folder of images, one image after another on one
//! thread, for counting its CPU with `valgrind --tool=callgrind` (and for
//! timing it): `cargo run --release --example detect_folder -- DIR BOARD
//! [--edge on|off] [--load-only]`.
//!
//! `BOARD` is `COLSxROWS` (inner corners of a chessboard) or `charuco`
//! (the Franka set's 5x7 DICT_6X6_250 board); `--edge` overrides
//! `DetectOptions::edge_model` (else the default); `--load-only` decodes
//! the images and detects nothing (the count to subtract). If `DIR` holds
//! `truth.json` (`{"file": [[x, y], ...]}`, the renders of
//! `detect::tests::write_renders`), the corners' RMS against it is printed
//! too. The corners' `refined` values are counted as they serialise, so
//! the same file builds against older versions of the library.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use tagan::board::BoardSpec;
use tagan::detect::{DetectOptions, Detection, detect_board};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(dir), Some(board)) = (args.first(), args.get(1)) else {
        eprintln!("usage: detect_folder DIR COLSxROWS|charuco [--edge on|off] [--load-only]");
        std::process::exit(2);
    };
    let flag = |name: &str| args.iter().position(|a| a == name);
    let mut opts = DetectOptions::default();
    if let Some(k) = flag("--edge") {
        opts.edge_model = args.get(k + 1).map(String::as_str) == Some("on");
    }
    let board = parse_board(board);
    let paths = images(Path::new(dir));
    let imgs: Vec<_> = paths
        .iter()
        .map(|p| tagan::capture::load_gray(p, None).expect("image"))
        .collect();
    if flag("--load-only").is_some() {
        println!("loaded {} images", imgs.len());
        return;
    }
    let truth = read_truth(Path::new(dir));
    let t0 = Instant::now();
    let (mut found, mut kinds, mut ss, mut n) = (0, BTreeMap::new(), 0.0, 0usize);
    for (path, img) in paths.iter().zip(&imgs) {
        let Ok(det) = detect_board(img, &board, &opts) else {
            continue;
        };
        found += 1;
        for c in &det.corners {
            let v = serde_json::to_value(c).expect("corner JSON");
            *kinds.entry(v["refined"].to_string()).or_insert(0usize) += 1;
        }
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if let Some(t) = truth.get(&name) {
            let (s, k) = squared_errors(&det, t);
            ss += s;
            n += k;
        }
    }
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    println!(
        "{dir}: found {found}/{} (edge_model {}), {ms:.1} ms, refined {kinds:?}",
        imgs.len(),
        opts.edge_model
    );
    if n > 0 {
        println!(
            "RMS vs truth {:.4} px over {n} corners",
            (ss / n as f64).sqrt()
        );
    }
}

fn parse_board(s: &str) -> BoardSpec {
    if s == "charuco" {
        return BoardSpec::Charuco {
            squares_x: 5,
            squares_y: 7,
            square_m: 0.034,
            marker_m: 0.028,
            dictionary: "DICT_6X6_250".into(),
        };
    }
    let (c, r) = s.split_once('x').expect("COLSxROWS");
    BoardSpec::Checkerboard {
        cols: c.parse().expect("cols"),
        rows: r.parse().expect("rows"),
        square_m: 0.025,
    }
}

/// The folder's images (`.jpg`, `.png`), by name; a folder of
/// `pose_NN/image.png` folders (the Franka set) gives those.
fn images(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .flat_map(|p| match p.is_dir() {
            true => vec![p.join("image.png")],
            false => vec![p],
        })
        .filter(|p| {
            p.is_file() && matches!(p.extension().and_then(|e| e.to_str()), Some("jpg" | "png"))
        })
        .collect();
    out.sort();
    out
}

fn read_truth(dir: &Path) -> BTreeMap<String, Vec<[f64; 2]>> {
    std::fs::read_to_string(dir.join("truth.json"))
        .ok()
        .and_then(|s| serde_json::from_str(&s).ok())
        .unwrap_or_default()
}

/// Sum of squared corner errors and their number, under the board
/// symmetry (identity or reversal) that fits best.
fn squared_errors(det: &Detection, truth: &[[f64; 2]]) -> (f64, usize) {
    let n = truth.len();
    if det.corners.len() != n {
        return (0.0, 0);
    }
    let sum = |rev: bool| -> f64 {
        det.corners
            .iter()
            .enumerate()
            .map(|(k, c)| {
                let t = truth[if rev { n - 1 - k } else { k }];
                (c.px.x - t[0]).powi(2) + (c.px.y - t[1]).powi(2)
            })
            .sum()
    };
    (sum(false).min(sum(true)), n)
}
