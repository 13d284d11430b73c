//! The hostile corpus of the earlier rounds, re-run against the release
//! binary: broken and malicious bags, images whose size fields lie, NaN
//! joints, YAML bombs and 100k-deep nesting in every YAML loader, URDF
//! loops, entity bombs and bad limits, bundles with impossible lenses and
//! a ragged covariance, and a report folder of someone else's files.
//!
//! Every input is generated here (seeded, small) in a scratch folder under
//! `std::env::temp_dir()`. Each case must be refused clearly: exit code 1,
//! a short stderr without a panic that names the file (or field), and
//! nothing new left behind in its folder (no partial outputs, no
//! `.NAME.tmp-PID` / `.NAME.import-PID` staging folders). One loop runs the
//! whole table and reports every failing case at once.

mod common;

use std::collections::{BTreeMap, BTreeSet};
use std::hash::{DefaultHasher, Hash, Hasher};
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use common::cdr::Cdr;

/// A case's input maker: writes its files into the case folder and returns
/// the command line (without the binary).
type Make = fn(&Path) -> Vec<String>;

/// One hostile input.
struct Case {
    /// The case's name (also its folder).
    name: &'static str,
    /// Writes the input, returns the arguments.
    make: Make,
    /// Texts the error must contain (each of them).
    expect: &'static [&'static str],
    /// Where the texts are looked for.
    seen_in: Seen,
}

/// Where a case's expected texts must appear.
#[derive(Clone, Copy, PartialEq)]
enum Seen {
    /// On stderr.
    Stderr,
    /// On stdout or stderr: `tagan detect` lists each image's error on
    /// stdout (its documented output) and sums up on stderr.
    Either,
}

const fn case(name: &'static str, make: Make, expect: &'static [&'static str]) -> Case {
    Case {
        name,
        make,
        expect,
        seen_in: Seen::Stderr,
    }
}

fn s(p: &Path) -> String {
    p.to_str().unwrap().to_string()
}

fn args(a: &[&str]) -> Vec<String> {
    a.iter().map(|x| x.to_string()).collect()
}

fn write(p: &Path, bytes: impl AsRef<[u8]>) {
    std::fs::write(p, bytes).unwrap();
}

/// The project's folder.
fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

// ---------------------------------------------------------------- bags

const JOINTS_TOPIC: &str = "/joint_states";
const IMAGE_TOPIC: &str = "/thumb_tip/image";

fn joint_msg(t: f64, q: &[f64]) -> Vec<u8> {
    let mut c = Cdr::new();
    c.header(t);
    c.u32(q.len() as u32);
    for k in 1..=q.len() {
        c.string(&format!("j{k}"));
    }
    c.u32(q.len() as u32);
    for v in q {
        c.f64(*v);
    }
    c.u32(0).u32(0);
    c.0
}

fn mono_msg(t: f64, w: u32, h: u32) -> Vec<u8> {
    let mut c = Cdr::new();
    c.header(t);
    c.u32(h).u32(w).string("mono8").u8(0);
    c.u32(w).bytes(&vec![128u8; (w * h) as usize]);
    c.0
}

/// A small bag of the bundled hand: joint states of `j1..j7` at 100 Hz for
/// 4 s (`q` at every sample) and three still `thumb_tip` images.
fn small_bag(path: &Path, q: [f64; 7]) {
    let mut w = mcap::Writer::new(BufWriter::new(std::fs::File::create(path).unwrap())).unwrap();
    let js = w
        .add_schema("sensor_msgs/msg/JointState", "ros2msg", b"")
        .unwrap();
    let is = w
        .add_schema("sensor_msgs/msg/Image", "ros2msg", b"")
        .unwrap();
    let jc = w
        .add_channel(js, JOINTS_TOPIC, "cdr", &BTreeMap::new())
        .unwrap();
    let ic = w
        .add_channel(is, IMAGE_TOPIC, "cdr", &BTreeMap::new())
        .unwrap();
    let mut msgs: Vec<(f64, u16, Vec<u8>)> = (0..400)
        .map(|i| {
            let t = 9.0 + i as f64 * 0.01;
            (t, jc, joint_msg(t, &q))
        })
        .collect();
    for k in 0..3 {
        let t = 10.0 + k as f64;
        msgs.push((t, ic, mono_msg(t, 320, 200)));
    }
    msgs.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (k, (t, ch, data)) in msgs.iter().enumerate() {
        let ns = (t * 1e9) as u64;
        let header = mcap::records::MessageHeader {
            channel_id: *ch,
            sequence: k as u32,
            log_time: ns,
            publish_time: ns,
        };
        w.write_to_known_channel(&header, data).unwrap();
    }
    w.finish().unwrap();
}

/// `captures import BAG --topic .. --joints-topic .. --rig chiba-mvhand --out DIR/out`.
fn import_args(dir: &Path, bag: &Path) -> Vec<String> {
    let topic = format!("{IMAGE_TOPIC}=thumb_tip");
    args(&[
        "captures",
        "import",
        &s(bag),
        "--topic",
        &topic,
        "--joints-topic",
        JOINTS_TOPIC,
        "--rig",
        "chiba-mvhand",
        "--out",
        &s(&dir.join("out")),
    ])
}

/// The byte offset of the first record of opcode `op` in an MCAP file
/// (records after the 8-byte magic: opcode u8, length u64, content).
fn mcap_record(bytes: &[u8], op: u8) -> usize {
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if bytes[at] == op {
            return at;
        }
        at += 9 + len;
    }
    panic!("no record {op:#x}");
}

fn bag_good(dir: &Path) -> Vec<String> {
    let bag = dir.join("good.mcap");
    small_bag(&bag, [0.1; 7]);
    import_args(dir, &bag)
}

fn bag_zero_bytes(dir: &Path) -> Vec<String> {
    let bag = dir.join("empty.mcap");
    write(&bag, b"");
    import_args(dir, &bag)
}

fn bag_random_bytes(dir: &Path) -> Vec<String> {
    let bag = dir.join("noise.mcap");
    let mut rng = ChaCha8Rng::seed_from_u64(30);
    let bytes: Vec<u8> = (0..8192).map(|_| rng.random()).collect();
    write(&bag, bytes);
    import_args(dir, &bag)
}

fn bag_truncated(dir: &Path) -> Vec<String> {
    let bag = dir.join("half.mcap");
    small_bag(&bag, [0.1; 7]);
    let bytes = std::fs::read(&bag).unwrap();
    write(&bag, &bytes[..bytes.len() / 2]);
    import_args(dir, &bag)
}

/// A chunk whose `uncompressed_size` says 2^40 bytes.
fn bag_chunk_claims_2_40_uncompressed(dir: &Path) -> Vec<String> {
    let bag = dir.join("huge_chunk.mcap");
    small_bag(&bag, [0.1; 7]);
    let mut bytes = std::fs::read(&bag).unwrap();
    // Chunk content: start u64, end u64, uncompressed_size u64, ...
    let at = mcap_record(&bytes, 0x06) + 9 + 16;
    bytes[at..at + 8].copy_from_slice(&(1u64 << 40).to_le_bytes());
    write(&bag, bytes);
    import_args(dir, &bag)
}

/// A chunk record whose length says 2^40 bytes.
fn bag_chunk_record_claims_2_40(dir: &Path) -> Vec<String> {
    let bag = dir.join("huge_record.mcap");
    small_bag(&bag, [0.1; 7]);
    let mut bytes = std::fs::read(&bag).unwrap();
    let at = mcap_record(&bytes, 0x06) + 1;
    bytes[at..at + 8].copy_from_slice(&(1u64 << 40).to_le_bytes());
    write(&bag, bytes);
    import_args(dir, &bag)
}

/// A chunk whose records field says 2^40 bytes.
fn bag_chunk_records_claim_2_40(dir: &Path) -> Vec<String> {
    let bag = dir.join("huge_records.mcap");
    small_bag(&bag, [0.1; 7]);
    let mut bytes = std::fs::read(&bag).unwrap();
    // ..., crc u32, compression string (u32 length + bytes), records u64 + bytes.
    let at = mcap_record(&bytes, 0x06) + 9 + 24 + 4;
    let clen = u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
    let at = at + 4 + clen;
    bytes[at..at + 8].copy_from_slice(&(1u64 << 40).to_le_bytes());
    write(&bag, bytes);
    import_args(dir, &bag)
}

fn bag_nan_joints(dir: &Path) -> Vec<String> {
    let bag = dir.join("nan_joints.mcap");
    let mut q = [0.1; 7];
    q[3] = f64::NAN;
    small_bag(&bag, q);
    import_args(dir, &bag)
}

// -------------------------------------------------------------- images

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 == 1 {
                (c >> 1) ^ 0xedb8_8320
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// A PNG of seeded noise, `w` x `h` grey.
fn noise_png(w: u32, h: u32, seed: u64) -> Vec<u8> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let img = image::GrayImage::from_fn(w, h, |_, _| image::Luma([rng.random()]));
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

/// The offset of a PNG's first chunk of type `kind` (its length field).
fn png_chunk(png: &[u8], kind: &[u8; 4]) -> usize {
    let mut at = 8;
    while at + 8 <= png.len() {
        let len = u32::from_be_bytes(png[at..at + 4].try_into().unwrap()) as usize;
        if &png[at + 4..at + 8] == kind {
            return at;
        }
        at += 12 + len;
    }
    panic!("no {kind:?} chunk");
}

/// A 16x16 PNG whose IHDR (CRC correct) claims 60000 x 60000 pixels.
fn png_huge_ihdr() -> Vec<u8> {
    let mut png = noise_png(16, 16, 1);
    let at = png_chunk(&png, b"IHDR");
    png[at + 8..at + 12].copy_from_slice(&60000u32.to_be_bytes());
    png[at + 12..at + 16].copy_from_slice(&60000u32.to_be_bytes());
    let crc = crc32(&png[at + 4..at + 8 + 13]);
    png[at + 21..at + 25].copy_from_slice(&crc.to_be_bytes());
    png
}

/// A 320x200 PNG cut in its image data: the IDAT claims more bytes than
/// the file has.
fn png_short_data() -> Vec<u8> {
    let png = noise_png(320, 200, 2);
    let at = png_chunk(&png, b"IDAT");
    png[..at + 8 + 1000].to_vec()
}

/// A 320x200 PNG whose IDAT length says 2^31 - 1 bytes.
fn png_idat_claims_2g() -> Vec<u8> {
    let mut png = noise_png(320, 200, 3);
    let at = png_chunk(&png, b"IDAT");
    png[at..at + 4].copy_from_slice(&0x7fff_ffffu32.to_be_bytes());
    png
}

/// A 320x200 JPEG of noise cut in half.
fn jpeg_truncated() -> Vec<u8> {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let img = image::GrayImage::from_fn(320, 200, |_, _| image::Luma([rng.random()]));
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Jpeg).unwrap();
    let bytes = out.into_inner();
    bytes[..bytes.len() / 2].to_vec()
}

/// A one-camera manifest of `thumb_tip` (the bundled rig) naming `image`,
/// with `joints` on its frame.
fn manifest(dir: &Path, image: &str, joints: &str) -> PathBuf {
    let m = dir.join("captures.yaml");
    write(
        &m,
        format!(
            "board: {{type: checkerboard, cols: 9, rows: 6, square_m: 0.025}}\n\
             rig: chiba-mvhand\n\
             cameras: [thumb_tip]\n\
             frames:\n  - joints: {joints}\n    images: {{thumb_tip: {image}}}\n"
        ),
    );
    m
}

const Q: &str = "[0.1, -0.2, 0.3, 1.2, 0.0, 0.4, 0.0]";

fn decode_args(dir: &Path, name: &str, bytes: Vec<u8>) -> Vec<String> {
    write(&dir.join(name), bytes);
    let m = manifest(dir, name, Q);
    args(&["captures", &s(&m), "--decode"])
}

fn detect_args(dir: &Path, name: &str, bytes: Vec<u8>) -> Vec<String> {
    let p = dir.join(name);
    write(&p, bytes);
    args(&[
        "detect",
        "--board",
        "9x6",
        "--overlay",
        &s(&dir.join("out")),
        &s(&p),
    ])
}

fn calibrate_args(dir: &Path, name: &str, bytes: Vec<u8>) -> Vec<String> {
    let p = dir.join(name);
    write(&p, bytes);
    args(&[
        "calibrate",
        "camera",
        "--board",
        "9x6",
        "--square",
        "0.025",
        "--out",
        &s(&dir.join("out.yaml")),
        &s(&p),
    ])
}

fn png_huge_decode(dir: &Path) -> Vec<String> {
    decode_args(dir, "huge.png", png_huge_ihdr())
}
fn png_huge_detect(dir: &Path) -> Vec<String> {
    detect_args(dir, "huge.png", png_huge_ihdr())
}
fn png_huge_calibrate(dir: &Path) -> Vec<String> {
    calibrate_args(dir, "huge.png", png_huge_ihdr())
}
fn png_short_decode(dir: &Path) -> Vec<String> {
    decode_args(dir, "short.png", png_short_data())
}
fn png_short_detect(dir: &Path) -> Vec<String> {
    detect_args(dir, "short.png", png_short_data())
}
fn png_short_calibrate(dir: &Path) -> Vec<String> {
    calibrate_args(dir, "short.png", png_short_data())
}
fn png_idat_2g_decode(dir: &Path) -> Vec<String> {
    decode_args(dir, "idat.png", png_idat_claims_2g())
}
fn jpeg_truncated_decode(dir: &Path) -> Vec<String> {
    decode_args(dir, "half.jpg", jpeg_truncated())
}
fn jpeg_truncated_detect(dir: &Path) -> Vec<String> {
    detect_args(dir, "half.jpg", jpeg_truncated())
}

// ---------------------------------------------------------- NaN joints

fn manifest_nan_joints(dir: &Path) -> Vec<String> {
    write(&dir.join("a.png"), noise_png(320, 200, 5));
    let m = manifest(dir, "a.png", "[0.1, -0.2, .nan, 1.2, 0.0, 0.4, 0.0]");
    args(&["captures", &s(&m)])
}

fn manifest_inf_joints(dir: &Path) -> Vec<String> {
    write(&dir.join("a.png"), noise_png(320, 200, 5));
    let m = manifest(dir, "a.png", "[0.1, -0.2, 0.3, .inf, 0.0, 0.4, 0.0]");
    args(&["captures", &s(&m)])
}

const CSV_HEAD: &str = "time_s,j1,j2,j3,j4,j5,j6,j7\n";

/// A joint CSV of 20 rows at 100 Hz from `t0`, row 10's `j3` NaN.
fn nan_csv(t0: f64) -> String {
    let mut csv = CSV_HEAD.to_string();
    for k in 0..20 {
        let j3 = if k == 10 {
            "NaN".to_string()
        } else {
            "0.3".into()
        };
        csv += &format!(
            "{:.3},0.1,-0.2,{j3},1.2,0.0,0.4,0.0\n",
            t0 + k as f64 * 0.01
        );
    }
    csv
}

fn trajectory_nan(dir: &Path) -> Vec<String> {
    write(&dir.join("a.png"), noise_png(320, 200, 6));
    write(&dir.join("joints.csv"), nan_csv(10.0));
    let m = dir.join("captures.yaml");
    write(
        &m,
        "board: {type: checkerboard, cols: 9, rows: 6, square_m: 0.025}\n\
         rig: chiba-mvhand\n\
         cameras: [thumb_tip]\n\
         joint_trajectory: joints.csv\n\
         frames:\n  - time_s: 10.05\n    images: {thumb_tip: a.png}\n",
    );
    args(&["captures", &s(&m)])
}

fn import_folder_nan(dir: &Path) -> Vec<String> {
    let images = dir.join("images");
    std::fs::create_dir(&images).unwrap();
    write(&images.join("thumb_tip_10.05.png"), noise_png(320, 200, 7));
    write(&dir.join("joints.csv"), nan_csv(10.0));
    args(&[
        "captures",
        "import",
        "--images",
        &s(&images),
        "--joints",
        &s(&dir.join("joints.csv")),
        "--rig",
        "chiba-mvhand",
        "--out",
        &s(&dir.join("out")),
    ])
}

// --------------------------------------------------------- YAML bombs

/// Billion laughs: nine levels of nine aliases (9^9 strings if expanded)
/// under keys no loader knows, then every alias used again.
fn laughs() -> String {
    let mut y = String::from(
        "lol0: &a0 [\"lol\", \"lol\", \"lol\", \"lol\", \"lol\", \"lol\", \"lol\", \"lol\", \"lol\"]\n",
    );
    for k in 1..=9 {
        let p = k - 1;
        y += &format!(
            "lol{k}: &a{k} [*a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}]\n"
        );
    }
    y += "lol: [*a9, *a9, *a9, *a9, *a9, *a9, *a9, *a9, *a9]\n";
    y
}

/// 100 000 nested flow sequences.
fn deep() -> String {
    let n = 100_000;
    format!("deep: {}{}\n", "[".repeat(n), "]".repeat(n))
}

/// Billion laughs as one flow sequence (the anchors inside it), for a
/// value a loader buffers before it knows the type (untagged and
/// internally tagged enums, flattened structs).
fn laugh_seq() -> String {
    let mut y = String::from(
        "[&a0 [\"lol\", \"lol\", \"lol\", \"lol\", \"lol\", \"lol\", \"lol\", \"lol\", \"lol\"]",
    );
    for k in 1..=9 {
        let p = k - 1;
        y += &format!(", &a{k} [*a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}]");
    }
    y + "]"
}

fn deep_seq() -> String {
    let n = 100_000;
    format!("{}{}", "[".repeat(n), "]".repeat(n))
}

const BOARD: &str = "type: checkerboard, cols: 9, rows: 6, square_m: 0.025";

fn manifest_board_laughs(dir: &Path) -> Vec<String> {
    let text = format!(
        "board: {{{BOARD}, lol: {}}}\ncameras: [thumb_tip]\nframes: []\n",
        laugh_seq()
    );
    loader(dir, "manifest", text)
}
fn manifest_board_deep(dir: &Path) -> Vec<String> {
    let text = format!(
        "board: {{{BOARD}, lol: {}}}\ncameras: [thumb_tip]\nframes: []\n",
        deep_seq()
    );
    loader(dir, "manifest", text)
}
fn manifest_camera_laughs(dir: &Path) -> Vec<String> {
    let text = format!(
        "board: {{{BOARD}}}\ncameras: [{{name: thumb_tip, lol: {}}}]\nframes: []\n",
        laugh_seq()
    );
    loader(dir, "manifest", text)
}
fn manifest_camera_deep(dir: &Path) -> Vec<String> {
    let text = format!(
        "board: {{{BOARD}}}\ncameras: [{{name: thumb_tip, lol: {}}}]\nframes: []\n",
        deep_seq()
    );
    loader(dir, "manifest", text)
}
fn manifest_boards_laughs(dir: &Path) -> Vec<String> {
    let text = format!(
        "boards:\n  - {{name: b, mount: world, {BOARD}, lol: {}}}\ncameras: [{{name: thumb_tip, board: b}}]\nframes: []\n",
        laugh_seq()
    );
    loader(dir, "manifest", text)
}
fn map_joints_laughs(dir: &Path) -> Vec<String> {
    let text = format!(
        "joints: {}\ncameras: {{{IMAGE_TOPIC}: thumb_tip}}\n",
        laugh_seq()
    );
    loader(dir, "topic-map", text)
}
fn map_joints_deep(dir: &Path) -> Vec<String> {
    let text = format!(
        "joints: {}\ncameras: {{{IMAGE_TOPIC}: thumb_tip}}\n",
        deep_seq()
    );
    loader(dir, "topic-map", text)
}
/// The bundled hand's rig.yaml (and URDF) with `lol: VALUE` in its target's board.
fn rig_board(dir: &Path, value: String) -> Vec<String> {
    let from = root().join("rigs/chiba-mvhand");
    std::fs::copy(
        from.join("chiba_mvhand.urdf"),
        dir.join("chiba_mvhand.urdf"),
    )
    .unwrap();
    let text = std::fs::read_to_string(from.join("rig.yaml")).unwrap();
    let board = "board: {type: checkerboard, cols: 8, rows: 5, square_m: 0.02}";
    assert!(text.contains(board));
    let text = text.replacen(
        board,
        &format!("board: {{type: checkerboard, cols: 8, rows: 5, square_m: 0.02, lol: {value}}}"),
        1,
    );
    loader(dir, "rig", text)
}
fn rig_board_laughs(dir: &Path) -> Vec<String> {
    rig_board(dir, laugh_seq())
}
fn rig_board_deep(dir: &Path) -> Vec<String> {
    rig_board(dir, deep_seq())
}

/// The command that loads `file` with each YAML loader, given its folder.
fn loader(dir: &Path, which: &str, text: String) -> Vec<String> {
    match which {
        "rig" => {
            write(&dir.join("rig.yaml"), text);
            args(&["rig", "check", "--rig", &s(dir)])
        }
        "bundle" => {
            let b = dir.join("bundle.yaml");
            write(&b, text);
            args(&[
                "uncertainty",
                "--bundle",
                &s(&b),
                "--out",
                &s(&dir.join("out")),
            ])
        }
        "truth" => {
            let b = dir.join("truth.yaml");
            write(&b, text);
            args(&[
                "synth",
                "--rig",
                "chiba-mvhand",
                "--truth",
                &s(&b),
                "--frames",
                "1",
                "--out",
                &s(&dir.join("out")),
            ])
        }
        "manifest" => {
            let m = dir.join("captures.yaml");
            write(&m, text);
            args(&["captures", &s(&m)])
        }
        "controller" => {
            let c = dir.join("controller.yaml");
            write(&c, text);
            args(&["config", "check", &s(&c)])
        }
        "catch-controller" => {
            let c = dir.join("controller.yaml");
            write(&c, text);
            args(&[
                "catch",
                "--nominal",
                "--truth",
                &s(&root().join("calibrations/chiba-mvhand.truth.yaml")),
                "--trials",
                "1",
                "--controller",
                &s(&c),
                "--plot",
                &s(&dir.join("out")),
            ])
        }
        "topic-map" => {
            let bag = dir.join("good.mcap");
            small_bag(&bag, [0.1; 7]);
            let m = dir.join("map.yaml");
            write(&m, text);
            args(&[
                "captures",
                "import",
                &s(&bag),
                "--map",
                &s(&m),
                "--rig",
                "chiba-mvhand",
                "--out",
                &s(&dir.join("out")),
            ])
        }
        "poses" => {
            let p = dir.join("poses.yaml");
            write(&p, text);
            args(&[
                "synth",
                "--rig",
                "chiba-mvhand",
                "--poses",
                &s(&p),
                "--out",
                &s(&dir.join("out")),
            ])
        }
        "ros-lens" => {
            let p = dir.join("camera_info.yaml");
            write(&p, text);
            args(&["import-lens", "--format", "ros", &s(&p)])
        }
        "opencv-lens" => {
            let p = dir.join("opencv.yaml");
            write(&p, format!("%YAML:1.0\n---\n{text}"));
            args(&["import-lens", "--format", "opencv", &s(&p)])
        }
        _ => unreachable!("{which}"),
    }
}

macro_rules! bombs {
    ($($loader:literal: $laughs:ident, $deep:ident, $file:literal;)*) => {
        $(
            fn $laughs(dir: &Path) -> Vec<String> {
                loader(dir, $loader, laughs())
            }
            fn $deep(dir: &Path) -> Vec<String> {
                loader(dir, $loader, deep())
            }
        )*
        fn bomb_cases() -> Vec<Case> {
            vec![$(
                case(concat!("yaml_laughs_", $loader), $laughs, &[$file]),
                case(concat!("yaml_deep_", $loader), $deep, &[$file]),
            )*]
        }
    };
}

bombs! {
    "rig": rig_laughs, rig_deep, "rig.yaml";
    "bundle": bundle_laughs, bundle_deep, "bundle.yaml";
    "truth": truth_laughs, truth_deep, "truth.yaml";
    "manifest": manifest_laughs, manifest_deep, "captures.yaml";
    "controller": controller_laughs, controller_deep, "controller.yaml";
    "catch-controller": catch_laughs, catch_deep, "controller.yaml";
    "topic-map": map_laughs, map_deep, "map.yaml";
    "poses": poses_laughs, poses_deep, "poses.yaml";
    "ros-lens": ros_laughs, ros_deep, "camera_info.yaml";
    "opencv-lens": opencv_laughs, opencv_deep, "opencv.yaml";
}

/// A manifest whose `rig:` is a folder with a bombed rig.yaml.
fn manifest_rig_laughs(dir: &Path) -> Vec<String> {
    let rig = dir.join("rig");
    std::fs::create_dir(&rig).unwrap();
    write(&rig.join("rig.yaml"), laughs());
    write(&dir.join("a.png"), noise_png(32, 32, 8));
    let m = dir.join("captures.yaml");
    write(
        &m,
        "board: {type: checkerboard, cols: 9, rows: 6, square_m: 0.025}\n\
         rig: rig\n\
         cameras: [thumb_tip]\n\
         frames:\n  - images: {thumb_tip: a.png}\n",
    );
    args(&[
        "calibrate",
        "--captures",
        &s(&m),
        "--out",
        &s(&dir.join("out.yaml")),
    ])
}

// ---------------------------------------------------------------- URDF

/// A small arm: base -> l1 -> tool (two revolute joints), a camera link on
/// the tool; `j2` written by `j2`, and `extra` before `</robot>`.
fn urdf(prolog: &str, name: &str, j2: &str, extra: &str) -> String {
    format!(
        r#"<?xml version="1.0"?>
{prolog}<robot name="{name}">
  <link name="base"/>
  <link name="l1"/>
  <link name="tool"/>
  <link name="cam"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  {j2}
  <joint name="jcam" type="fixed">
    <parent link="tool"/><child link="cam"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
  </joint>
{extra}</robot>
"#
    )
}

fn j2(axis: &str, lower: &str, upper: &str) -> String {
    format!(
        r#"<joint name="j2" type="revolute">
    <parent link="l1"/><child link="tool"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="{axis}"/>
    <limit lower="{lower}" upper="{upper}" effort="1" velocity="1"/>
  </joint>"#
    )
}

fn rig_new(dir: &Path, text: String) -> Vec<String> {
    let f = dir.join("arm.urdf");
    write(&f, text);
    args(&[
        "rig",
        "new",
        "--urdf",
        &s(&f),
        "--base",
        "base",
        "--tool",
        "tool",
        "--camera",
        "c=cam",
        "--out",
        &s(&dir.join("out")),
    ])
}

fn urdf_good(dir: &Path) -> Vec<String> {
    rig_new(dir, urdf("", "arm", &j2("0 1 0", "-1", "1"), ""))
}

/// `l1` is its own ancestor: l1 -> tool -> l1 besides base -> l1.
fn urdf_joint_loop(dir: &Path) -> Vec<String> {
    let back = r#"  <joint name="jback" type="revolute">
    <parent link="tool"/><child link="l1"/>
    <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
"#;
    rig_new(dir, urdf("", "arm", &j2("0 1 0", "-1", "1"), back))
}

/// A loop with no root: a -> b -> a beside the arm.
fn urdf_pure_cycle(dir: &Path) -> Vec<String> {
    let cycle = r#"  <link name="a"/><link name="b"/>
  <joint name="jab" type="fixed"><parent link="a"/><child link="b"/></joint>
  <joint name="jba" type="fixed"><parent link="b"/><child link="a"/></joint>
"#;
    rig_new(dir, urdf("", "arm", &j2("0 1 0", "-1", "1"), cycle))
}

/// A self-parented joint: `self` is its own parent.
fn urdf_self_parent(dir: &Path) -> Vec<String> {
    let selfj = r#"  <link name="self"/>
  <joint name="jself" type="fixed"><parent link="self"/><child link="self"/></joint>
"#;
    rig_new(dir, urdf("", "arm", &j2("0 1 0", "-1", "1"), selfj))
}

fn urdf_entity_bomb(dir: &Path) -> Vec<String> {
    let mut dtd = String::from("<!DOCTYPE robot [\n  <!ENTITY e0 \"lol\">\n");
    for k in 1..=9 {
        let p = k - 1;
        dtd += &format!(
            "  <!ENTITY e{k} \"&e{p};&e{p};&e{p};&e{p};&e{p};&e{p};&e{p};&e{p};&e{p};&e{p};\">\n"
        );
    }
    dtd += "]>\n";
    rig_new(dir, urdf(&dtd, "&e9;", &j2("0 1 0", "-1", "1"), ""))
}

fn urdf_external_entity(dir: &Path) -> Vec<String> {
    let dtd = "<!DOCTYPE robot [<!ENTITY x SYSTEM \"file:///etc/passwd\">]>\n";
    rig_new(dir, urdf(dtd, "&x;", &j2("0 1 0", "-1", "1"), ""))
}

fn urdf_lower_above_upper(dir: &Path) -> Vec<String> {
    rig_new(dir, urdf("", "arm", &j2("0 1 0", "1", "-1"), ""))
}

fn urdf_limit_nan(dir: &Path) -> Vec<String> {
    rig_new(dir, urdf("", "arm", &j2("0 1 0", "NaN", "1"), ""))
}

fn urdf_axis_zero(dir: &Path) -> Vec<String> {
    rig_new(dir, urdf("", "arm", &j2("0 0 0", "-1", "1"), ""))
}

fn urdf_axis_nan(dir: &Path) -> Vec<String> {
    rig_new(dir, urdf("", "arm", &j2("NaN 0 1", "-1", "1"), ""))
}

fn urdf_origin_nan(dir: &Path) -> Vec<String> {
    let j = j2("0 1 0", "-1", "1").replace("xyz=\"0 0 0.3\"", "xyz=\"0 NaN 0.3\"");
    rig_new(dir, urdf("", "arm", &j, ""))
}

fn urdf_deep_xml(dir: &Path) -> Vec<String> {
    let n = 100_000;
    let deep = format!(
        "  <link name=\"x\">{}{}</link>\n",
        "<a>".repeat(n),
        "</a>".repeat(n)
    );
    rig_new(dir, urdf("", "arm", &j2("0 1 0", "-1", "1"), &deep))
}

// ------------------------------------------------------------- bundles

/// The committed bundle with `from` (the first match) replaced by `to`.
fn edited_bundle(dir: &Path, from: &str, to: &str) -> Vec<String> {
    let text = std::fs::read_to_string(root().join("calibrations/chiba-mvhand.yaml")).unwrap();
    assert!(text.contains(from), "`{from}` not in the bundle");
    let b = dir.join("bundle.yaml");
    write(&b, text.replacen(from, to, 1));
    args(&[
        "uncertainty",
        "--bundle",
        &s(&b),
        "--out",
        &s(&dir.join("out")),
    ])
}

fn bundle_fx_nan(dir: &Path) -> Vec<String> {
    edited_bundle(dir, "fx: 164.78649268112426", "fx: .nan")
}
fn bundle_fx_zero(dir: &Path) -> Vec<String> {
    edited_bundle(dir, "fx: 164.78649268112426", "fx: 0.0")
}
fn bundle_fy_negative(dir: &Path) -> Vec<String> {
    edited_bundle(dir, "fy: 164.6408370427455", "fy: -164.6408370427455")
}
fn bundle_cx_inf(dir: &Path) -> Vec<String> {
    edited_bundle(dir, "cx: 157.14270771201075", "cx: .inf")
}
fn bundle_k1_nan(dir: &Path) -> Vec<String> {
    edited_bundle(dir, "- 0.019500536814099682", "- .nan")
}
fn bundle_sigma_negative(dir: &Path) -> Vec<String> {
    edited_bundle(dir, "fx: 0.025504397296361586", "fx: -0.025504397296361586")
}
/// A camera's board bow with a NaN sag.
fn bundle_warp_nan(dir: &Path) -> Vec<String> {
    edited_bundle(
        dir,
        "  status: ok\n",
        "  status: ok\n  board_warp:\n    sag_m: [.nan, 0.0]\n    std_m: [0.0, 0.0]\n",
    )
}
/// The first covariance row of `thumb_tip` one value short.
fn bundle_covariance_ragged(dir: &Path) -> Vec<String> {
    edited_bundle(
        dir,
        "      - - 0.00012339024944160875\n        - 6.634204679889211e-6\n",
        "      - - 0.00012339024944160875\n",
    )
}
fn bundle_covariance_nan(dir: &Path) -> Vec<String> {
    edited_bundle(
        dir,
        "      - - 0.00012339024944160875\n",
        "      - - .nan\n",
    )
}

// -------------------------------------------------------------- lenses

fn ros_lens(fx: &str) -> String {
    format!(
        "camera_name: c\ncamera_matrix: {{rows: 3, cols: 3, data: [{fx}, 0, 160, 0, 200, 100, 0, 0, 1]}}\n\
         distortion_model: plumb_bob\n\
         distortion_coefficients: {{rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}}\n"
    )
}

fn lens_nan(dir: &Path) -> Vec<String> {
    let p = dir.join("camera_info.yaml");
    write(&p, ros_lens(".nan"));
    args(&["import-lens", "--format", "ros", &s(&p)])
}

fn lens_negative(dir: &Path) -> Vec<String> {
    let p = dir.join("camera_info.yaml");
    write(&p, ros_lens("-200"));
    args(&["import-lens", "--format", "ros", &s(&p)])
}

/// The topic map names one topic twice (a YAML duplicate key).
fn map_duplicate_topic(dir: &Path) -> Vec<String> {
    loader(
        dir,
        "topic-map",
        format!(
            "joints: {JOINTS_TOPIC}\ncameras:\n  {IMAGE_TOPIC}: thumb_tip\n  {IMAGE_TOPIC}: left_tip\n"
        ),
    )
}

/// `--map` and `--topic` give one topic two cameras.
fn map_contradicts_topic(dir: &Path) -> Vec<String> {
    let mut a = loader(
        dir,
        "topic-map",
        format!("joints: {JOINTS_TOPIC}\ncameras:\n  {IMAGE_TOPIC}: thumb_tip\n"),
    );
    a.push("--topic".into());
    a.push(format!("{IMAGE_TOPIC}=left_tip"));
    a
}

// -------------------------------------------------------------- report

/// A capture set of the committed bundle's truth (one frame) and a report
/// folder of someone else's files.
fn report_foreign(dir: &Path) -> Vec<String> {
    let set = dir.join("set");
    let truth = root().join("calibrations/chiba-mvhand.truth.yaml");
    let out = Command::new(env!("CARGO_BIN_EXE_tagan"))
        .args(["synth", "--rig", "chiba-mvhand", "--truth"])
        .arg(&truth)
        .args(["--frames", "2", "--seed", "3", "--out"])
        .arg(&set)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "synth: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mine = dir.join("mine");
    std::fs::create_dir_all(mine.join("photos")).unwrap();
    write(&mine.join("thesis.tex"), "\\chapter{Results}\n");
    write(&mine.join("photos/cat.png"), noise_png(8, 8, 9));
    write(&mine.join("index.html"), "<p>my page</p>\n");
    args(&[
        "validate",
        "--bundle",
        &s(&root().join("calibrations/chiba-mvhand.yaml")),
        "--captures",
        &s(&set.join("captures.yaml")),
        "--report",
        &s(&mine),
    ])
}

// ---------------------------------------------------------- the table

fn cases() -> Vec<Case> {
    let mut v = vec![
        case("bag_zero_bytes", bag_zero_bytes, &["empty.mcap"]),
        case("bag_random_bytes", bag_random_bytes, &["noise.mcap"]),
        case("bag_truncated_half", bag_truncated, &["half.mcap"]),
        case(
            "bag_chunk_uncompressed_2^40",
            bag_chunk_claims_2_40_uncompressed,
            &["huge_chunk.mcap"],
        ),
        case(
            "bag_chunk_record_length_2^40",
            bag_chunk_record_claims_2_40,
            &["huge_record.mcap"],
        ),
        case(
            "bag_chunk_records_length_2^40",
            bag_chunk_records_claim_2_40,
            &["huge_records.mcap"],
        ),
        case("bag_nan_joints", bag_nan_joints, &[JOINTS_TOPIC]),
        case("png_60000^2_decode", png_huge_decode, &["huge.png"]),
        Case {
            seen_in: Seen::Either,
            ..case("png_60000^2_detect", png_huge_detect, &["huge.png"])
        },
        case("png_60000^2_calibrate", png_huge_calibrate, &["huge.png"]),
        case("png_short_idat_decode", png_short_decode, &["short.png"]),
        Case {
            seen_in: Seen::Either,
            ..case("png_short_idat_detect", png_short_detect, &["short.png"])
        },
        case(
            "png_short_idat_calibrate",
            png_short_calibrate,
            &["short.png"],
        ),
        case("png_idat_2^31_decode", png_idat_2g_decode, &["idat.png"]),
        case(
            "jpeg_truncated_decode",
            jpeg_truncated_decode,
            &["half.jpg"],
        ),
        Case {
            seen_in: Seen::Either,
            ..case(
                "jpeg_truncated_detect",
                jpeg_truncated_detect,
                &["half.jpg"],
            )
        },
        case(
            "manifest_nan_joints",
            manifest_nan_joints,
            &["captures.yaml", "joints"],
        ),
        case(
            "manifest_inf_joints",
            manifest_inf_joints,
            &["captures.yaml", "joints"],
        ),
        case("trajectory_csv_nan", trajectory_nan, &["joints.csv"]),
        case("import_folder_csv_nan", import_folder_nan, &["joints.csv"]),
    ];
    v.extend(bomb_cases());
    v.extend([
        case(
            "yaml_laughs_manifest_board",
            manifest_board_laughs,
            &["captures.yaml"],
        ),
        case(
            "yaml_deep_manifest_board",
            manifest_board_deep,
            &["captures.yaml"],
        ),
        case(
            "yaml_laughs_manifest_camera",
            manifest_camera_laughs,
            &["captures.yaml"],
        ),
        case(
            "yaml_deep_manifest_camera",
            manifest_camera_deep,
            &["captures.yaml"],
        ),
        case(
            "yaml_laughs_manifest_boards",
            manifest_boards_laughs,
            &["captures.yaml"],
        ),
        case(
            "yaml_laughs_topic-map_joints",
            map_joints_laughs,
            &["map.yaml"],
        ),
        case("yaml_deep_topic-map_joints", map_joints_deep, &["map.yaml"]),
        case("yaml_laughs_rig_board", rig_board_laughs, &["rig.yaml"]),
        case("yaml_deep_rig_board", rig_board_deep, &["rig.yaml"]),
    ]);
    v.extend([
        case(
            "yaml_laughs_manifest_rig",
            manifest_rig_laughs,
            &["rig.yaml"],
        ),
        case("urdf_joint_loop", urdf_joint_loop, &["arm.urdf", "l1"]),
        case("urdf_pure_cycle", urdf_pure_cycle, &["arm.urdf"]),
        case("urdf_self_parent", urdf_self_parent, &["arm.urdf", "self"]),
        case("urdf_entity_bomb", urdf_entity_bomb, &["arm.urdf"]),
        case("urdf_external_entity", urdf_external_entity, &["arm.urdf"]),
        case(
            "urdf_lower_above_upper",
            urdf_lower_above_upper,
            &["arm.urdf", "j2"],
        ),
        case("urdf_limit_nan", urdf_limit_nan, &["arm.urdf", "j2"]),
        case("urdf_axis_zero", urdf_axis_zero, &["arm.urdf", "j2"]),
        case("urdf_axis_nan", urdf_axis_nan, &["arm.urdf", "j2"]),
        case("urdf_origin_nan", urdf_origin_nan, &["arm.urdf", "j2"]),
        case("urdf_deep_xml_100k", urdf_deep_xml, &["arm.urdf"]),
        case("bundle_fx_nan", bundle_fx_nan, &["bundle.yaml", "fx"]),
        case("bundle_fx_zero", bundle_fx_zero, &["bundle.yaml", "fx"]),
        case(
            "bundle_fy_negative",
            bundle_fy_negative,
            &["bundle.yaml", "fy"],
        ),
        case("bundle_cx_inf", bundle_cx_inf, &["bundle.yaml", "cx"]),
        case(
            "bundle_distortion_nan",
            bundle_k1_nan,
            &["bundle.yaml", "thumb_tip"],
        ),
        case(
            "bundle_sigma_negative",
            bundle_sigma_negative,
            &["bundle.yaml", "thumb_tip"],
        ),
        case(
            "bundle_board_warp_nan",
            bundle_warp_nan,
            &["bundle.yaml", "board_warp"],
        ),
        case(
            "bundle_covariance_ragged",
            bundle_covariance_ragged,
            &["bundle.yaml", "covariance"],
        ),
        case(
            "bundle_covariance_nan",
            bundle_covariance_nan,
            &["bundle.yaml", "covariance"],
        ),
        case("import_lens_fx_nan", lens_nan, &["camera_info.yaml"]),
        case(
            "import_lens_fx_negative",
            lens_negative,
            &["camera_info.yaml"],
        ),
        case(
            "topic_map_duplicate_topic",
            map_duplicate_topic,
            &["map.yaml", IMAGE_TOPIC],
        ),
        case(
            "topic_map_contradicts_topic",
            map_contradicts_topic,
            &[IMAGE_TOPIC, "thumb_tip", "left_tip"],
        ),
        case(
            "validate_report_foreign_folder",
            report_foreign,
            &["mine", ".tagan-report"],
        ),
    ]);
    v
}

// -------------------------------------------------------------- runner

/// Every entry below `dir` (relative path) with its size and a hash of its
/// bytes (`None` for folders).
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Option<(u64, u64)>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let e = e.unwrap();
            let p = e.path();
            let rel = p.strip_prefix(dir).unwrap().to_path_buf();
            if e.file_type().unwrap().is_dir() {
                stack.push(p);
                out.insert(rel, None);
            } else {
                let bytes = std::fs::read(&p).unwrap_or_default();
                let mut h = DefaultHasher::new();
                bytes.hash(&mut h);
                out.insert(rel, Some((bytes.len() as u64, h.finish())));
            }
        }
    }
    out
}

/// What a run did.
struct Run {
    code: Option<i32>,
    signal: Option<i32>,
    stdout: String,
    stderr: String,
    seconds: f64,
    timed_out: bool,
}

const TIMEOUT: Duration = Duration::from_secs(20);

/// Runs tagan in `cwd` with its output in files under `logs` (no pipe to
/// fill), an address-space cap of 8 GiB so a bomb cannot take the
/// machine, and a time limit.
fn run(cwd: &Path, logs: &Path, name: &str, argv: &[String]) -> Run {
    let out_path = logs.join(format!("{name}.stdout"));
    let err_path = logs.join(format!("{name}.stderr"));
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tagan"));
    cmd.args(argv)
        .current_dir(cwd)
        .env_remove("RUST_BACKTRACE")
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out_path).unwrap())
        .stderr(std::fs::File::create(&err_path).unwrap());
    #[cfg(unix)]
    unsafe {
        use std::os::unix::process::CommandExt;
        cmd.pre_exec(|| {
            let cap = 8u64 << 30;
            let lim = libc::rlimit {
                rlim_cur: cap as libc::rlim_t,
                rlim_max: cap as libc::rlim_t,
            };
            libc::setrlimit(libc::RLIMIT_AS, &lim);
            Ok(())
        });
    }
    let start = Instant::now();
    let mut child = cmd.spawn().expect("tagan starts");
    let mut timed_out = false;
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        if start.elapsed() > TIMEOUT {
            timed_out = true;
            let _ = child.kill();
            break child.wait().unwrap();
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    #[cfg(unix)]
    let signal = std::os::unix::process::ExitStatusExt::signal(&status);
    #[cfg(not(unix))]
    let signal = None;
    let read = |p: &Path| String::from_utf8_lossy(&std::fs::read(p).unwrap()).into_owned();
    Run {
        code: status.code(),
        signal,
        stdout: read(&out_path),
        stderr: read(&err_path),
        seconds: start.elapsed().as_secs_f64(),
        timed_out,
    }
}

/// At most this many lines and bytes on stderr.
const MAX_LINES: usize = 4;
const MAX_BYTES: usize = 1500;

/// What is wrong with a run of a hostile case (empty: refused as it must).
fn judge(c: &Case, r: &Run, added: &[String]) -> Vec<String> {
    let mut bad = Vec::new();
    if r.timed_out {
        bad.push(format!("timed out after {} s", TIMEOUT.as_secs()));
    }
    if r.code != Some(1) {
        bad.push(match (r.code, r.signal) {
            (_, Some(sig)) => format!("killed by signal {sig}, not exit 1"),
            (Some(code), _) => format!("exit {code}, not 1"),
            _ => "no exit code".to_string(),
        });
    }
    let lines = r.stderr.lines().count();
    if r.stderr.trim().is_empty() {
        bad.push("stderr is empty".into());
    } else if lines > MAX_LINES || r.stderr.len() > MAX_BYTES {
        bad.push(format!(
            "stderr is long ({lines} lines, {} bytes)",
            r.stderr.len()
        ));
    }
    if r.stderr.contains("panicked at") || r.stderr.contains("RUST_BACKTRACE") {
        bad.push("panicked".into());
    }
    let seen = match c.seen_in {
        Seen::Stderr => r.stderr.clone(),
        Seen::Either => format!("{}{}", r.stdout, r.stderr),
    };
    for w in c.expect {
        if !seen.contains(w) {
            bad.push(format!("`{w}` not in the error"));
        }
    }
    if !added.is_empty() {
        bad.push(format!("left behind: {}", added.join(", ")));
    }
    bad
}

/// What changed in a case folder: entries added, removed or rewritten.
fn changes(
    before: &BTreeMap<PathBuf, Option<(u64, u64)>>,
    after: &BTreeMap<PathBuf, Option<(u64, u64)>>,
) -> Vec<String> {
    let keys: BTreeSet<&PathBuf> = before.keys().chain(after.keys()).collect();
    keys.into_iter()
        .filter_map(|k| match (before.get(k), after.get(k)) {
            (None, Some(_)) => Some(format!("+{}", k.display())),
            (Some(_), None) => Some(format!("-{}", k.display())),
            (Some(a), Some(b)) if a != b => Some(format!("~{}", k.display())),
            _ => None,
        })
        .collect()
}

fn first_line(t: &str) -> String {
    let l = t.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
    if l.len() > 160 {
        format!("{}...", &l[..l.floor_char_boundary(160)])
    } else {
        l.to_string()
    }
}

#[test]
fn the_hostile_corpus_is_refused_clearly_and_leaves_nothing_behind() {
    let t0 = Instant::now();
    let scratch = std::env::temp_dir().join(format!("tagan-hostile-corpus-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&scratch);
    let logs = scratch.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    let mut failures = Vec::new();

    // Controls: the generators make inputs tagan accepts when not broken,
    // so the refusals below are of the damage, not of the generator.
    for (name, make) in [
        ("control_good_bag", bag_good as Make),
        ("control_good_urdf", urdf_good),
    ] {
        let dir = scratch.join(name);
        std::fs::create_dir_all(&dir).unwrap();
        let argv = make(&dir);
        let r = run(&dir, &logs, name, &argv);
        println!("{name:<34} exit {:?} {:.2} s", r.code, r.seconds);
        if r.code != Some(0) {
            failures.push(format!(
                "{name}: exit {:?} (a control must succeed): {}",
                r.code,
                first_line(&r.stderr)
            ));
        }
    }

    let mut table = Vec::new();
    for c in cases() {
        let dir = scratch.join(c.name.replace('^', "pow"));
        std::fs::create_dir_all(&dir).unwrap();
        let argv = (c.make)(&dir);
        let before = snapshot(&dir);
        let r = run(&dir, &logs, c.name, &argv);
        let added = changes(&before, &snapshot(&dir));
        let bad = judge(&c, &r, &added);
        let code = match (r.code, r.signal) {
            (Some(c), _) => c.to_string(),
            (_, Some(sig)) => format!("sig{sig}"),
            _ => "?".into(),
        };
        let verdict = if bad.is_empty() { "ok" } else { "FAIL" };
        table.push(format!(
            "{:<34} {:<4} exit {:<5} {:>5.2} s  {}",
            c.name,
            verdict,
            code,
            r.seconds,
            first_line(&r.stderr)
        ));
        if !bad.is_empty() {
            failures.push(format!(
                "{}: {}\n    args: {}\n    stderr: {}\n    stdout: {}",
                c.name,
                bad.join("; "),
                argv.join(" "),
                first_line(&r.stderr),
                first_line(&r.stdout)
            ));
        }
    }
    println!("{}", table.join("\n"));
    println!("whole corpus {:.1} s", t0.elapsed().as_secs_f64());
    if failures.is_empty() {
        let _ = std::fs::remove_dir_all(&scratch);
    }
    assert!(
        failures.is_empty(),
        "{} of the hostile corpus not refused as they must be (inputs and logs kept in {}):\n{}",
        failures.len(),
        scratch.display(),
        failures.join("\n")
    );
}
