//! The user guide cannot drift from the binary: every command in README.md
//! and `docs/` is run here.
//!
//! A command is a `$ ` line (continued by a trailing `\`) in a fenced block
//! tagged `console`. The guide's chapters (`docs/guide/`, in the order
//! `docs/README.md` lists them) run as one bash script in one fresh folder,
//! as a user works through them: a later chapter reads what an earlier one
//! wrote (the rig of "Your rig" is calibrated in "Calibrating"). README.md
//! and each reference page run alone, each in a folder of its own. A
//! folder holds links to the repository's `rigs/`, `calibrations/` and
//! `tests/data/`, so the guide's paths are the ones a user types in a
//! clone, and the recording "Capturing" imports (`session.mcap`, a ROS 2
//! bag of a synthetic session written by this test: no bag is vendored). Each command must exit 0, or the code a trailing
//! `# exit N` names (3: ran, result not usable). A line ending in `&` runs in
//! the background. Lines of a block that are not commands are what the
//! command prints, for the reader; they are not compared (figures move
//! with the seed, the machine and the code).
//!
//! Blocks tagged `console live` need the cargo feature `live` (GStreamer):
//! without it they are skipped, and said so; `.ci/run` runs this test with
//! the feature too. A `tagan` command in any other fenced block is an error
//! (it would go untested).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use tagan::capture::CaptureSet;

use common::bag::{Msg, arm_at, frame_stamps, write_bag};
use common::cdr::Cdr;

/// One command of a page: where it is, what to run, the exit it must give.
#[derive(Debug, Clone, PartialEq)]
struct GuideCommand {
    page: String,
    line: usize,
    text: String,
    exit: i32,
    live: bool,
}

/// A fenced block's opening: its language and its tags after it.
fn fence_info(line: &str) -> Option<Vec<&str>> {
    let rest = line.trim_start().strip_prefix("```")?;
    Some(rest.split_whitespace().collect())
}

/// The commands of a page's `console` blocks, and the lines of other fenced
/// blocks that start with `tagan` (untested commands).
fn parse(name: &str, page: &str) -> (Vec<GuideCommand>, Vec<usize>) {
    let (mut commands, mut untested) = (Vec::new(), Vec::new());
    let mut block: Option<Vec<&str>> = None;
    let mut pending: Option<GuideCommand> = None;
    for (i, line) in page.lines().enumerate() {
        let n = i + 1;
        if let Some(info) = block.as_ref() {
            if line.trim_start().starts_with("```") {
                block = None;
                continue;
            }
            let console = info.first() == Some(&"console");
            if let Some(mut c) = pending.take() {
                c.text.push('\n');
                c.text.push_str(line);
                if line.ends_with('\\') {
                    pending = Some(c);
                } else {
                    commands.push(finish(c));
                }
            } else if let Some(cmd) = line.strip_prefix("$ ").filter(|_| console) {
                let c = GuideCommand {
                    page: name.to_string(),
                    line: n,
                    text: cmd.to_string(),
                    exit: 0,
                    live: info.contains(&"live"),
                };
                if cmd.ends_with('\\') {
                    pending = Some(c);
                } else {
                    commands.push(finish(c));
                }
            } else if !console && is_tagan(line) {
                untested.push(n);
            }
        } else if let Some(info) = fence_info(line) {
            block = Some(info);
        } else if line.starts_with("    ") && is_tagan(line) {
            untested.push(n); // an indented code block
        }
    }
    (commands, untested)
}

/// A command with its `# exit N` read off its end.
fn finish(mut c: GuideCommand) -> GuideCommand {
    if let Some((cmd, code)) = c.text.rsplit_once("# exit ")
        && let Ok(code) = code.trim().parse()
    {
        c.exit = code;
        c.text = cmd.trim_end().to_string();
    }
    c
}

/// A line that runs tagan (`tagan ...`, `$ tagan ...`). README's first
/// block, `cargo run --release -- demo` and `cargo test --release`, is what
/// `.ci/run` itself runs.
fn is_tagan(line: &str) -> bool {
    let l = line.trim_start();
    // `$ tagan`, and a host's prompt `B$ tagan`.
    let l = l
        .split_once("$ ")
        .map_or(l, |(p, rest)| if p.contains(' ') { l } else { rest });
    l.starts_with("tagan ")
}

/// The bash script that runs `commands` in order, each checked for its exit.
fn script(commands: &[GuideCommand]) -> String {
    // Background commands end with the script, passed or failed: an
    // orphan would hold the test's pipes open.
    let mut s = String::from("set -o pipefail\ntrap 'kill $(jobs -p) 2>/dev/null' EXIT\n");
    for c in commands {
        let shown = c.text.replace('\'', "'\\''");
        s.push_str(&format!("echo '+ {}:{}: {shown}'\n", c.page, c.line));
        if c.text.trim_end().ends_with('&') {
            s.push_str(&format!("{}\n", c.text));
            continue;
        }
        s.push_str(&format!(
            "{}\nrc=$?\nif [ $rc -ne {exit} ]; then echo \"guide: {page}:{line}: exit $rc, \
             the guide says {exit}\" >&2; exit 1; fi\n",
            c.text,
            exit = c.exit,
            page = c.page,
            line = c.line
        ));
    }
    s
}

/// The repository (README.md, docs/, rigs/ live here).
fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// README.md and every Markdown file below docs/, sorted.
fn pages() -> Vec<PathBuf> {
    let mut v = vec![root().join("README.md")];
    let mut stack = vec![root().join("docs")];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "md") {
                v.push(p);
            }
        }
    }
    v.sort();
    v
}

/// A page's name relative to the repository (`docs/guide/rig.md`).
fn rel(p: &Path) -> String {
    p.strip_prefix(root()).unwrap().display().to_string()
}

/// A fresh folder for one page's commands, with links to the repository's
/// inputs.
fn sandbox(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("guide")
        .join(name.replace(['/', '.'], "_"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("tests")).unwrap();
    for input in ["rigs", "calibrations", "tests/data"] {
        std::os::unix::fs::symlink(root().join(input), d.join(input)).unwrap();
    }
    d
}

/// Runs `commands` in `dir`; the failure's log tail on error.
fn run_in(dir: &Path, name: &str, commands: &[GuideCommand]) -> Result<(), String> {
    let bin = Path::new(env!("CARGO_BIN_EXE_tagan")).parent().unwrap();
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    std::fs::write(dir.join("guide.sh"), script(commands)).unwrap();
    let out = Command::new("timeout")
        .args(["900", "bash", "guide.sh"])
        .current_dir(dir)
        .env("PATH", path)
        .output()
        .map_err(|e| format!("{name}: cannot run bash: {e}"))?;
    if out.status.success() {
        return Ok(());
    }
    let tail = |b: &[u8]| {
        let s = String::from_utf8_lossy(b);
        let lines: Vec<&str> = s.lines().collect();
        lines[lines.len().saturating_sub(25)..].join("\n")
    };
    Err(format!(
        "{name} (ran in {}):\n--- stdout (tail)\n{}\n--- stderr (tail)\n{}",
        dir.display(),
        tail(&out.stdout),
        tail(&out.stderr)
    ))
}

/// Runs one page's commands in a fresh folder.
fn run_page(name: &str, commands: &[GuideCommand]) -> Result<(), String> {
    run_in(&sandbox(name), name, commands)
}

/// The guide's chapters in the order docs/README.md lists them.
fn chapters() -> Vec<PathBuf> {
    let index = std::fs::read_to_string(root().join("docs/README.md")).unwrap();
    let mut v: Vec<PathBuf> = Vec::new();
    for l in links(&index) {
        let p = root().join("docs").join(&l);
        if l.starts_with("guide/") && !v.contains(&p) {
            v.push(p);
        }
    }
    v
}

/// The commands of `pages` that this build can run, and how many live
/// commands it skipped.
fn runnable(pages: &[PathBuf]) -> (Vec<GuideCommand>, usize) {
    let live_built = cfg!(feature = "live");
    let (mut run, mut skipped) = (Vec::new(), 0);
    for p in pages {
        let (commands, _) = parse(&rel(p), &std::fs::read_to_string(p).unwrap());
        skipped += commands.iter().filter(|c| c.live && !live_built).count();
        run.extend(commands.into_iter().filter(|c| live_built || !c.live));
    }
    (run, skipped)
}

/// `dir/session.mcap`: a ROS 2 bag of a synthetic `chiba-mvhand` session,
/// three cameras' images (PNG, `CompressedImage`) and the arm's
/// `JointState` at 100 Hz, still at each view; `dir/map.yaml` maps it.
fn write_session_bag(dir: &Path) {
    let src = dir.join("bag-source");
    let out = Command::new(env!("CARGO_BIN_EXE_tagan"))
        .args(["synth", "--frames", "30", "--seed", "4", "--out"])
        .arg(&src)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let set = CaptureSet::load(&src.join("captures.yaml")).unwrap();
    let cameras = ["thumb_tip", "palm_left", "stereo_left"];
    let (stamps, q) = frame_stamps(&set);
    let names = ["j1", "j2", "j3", "j4", "j5", "j6", "j7"];
    let mut msgs: Vec<Msg> = (0..=(100 * (stamps.len() + 1)))
        .map(|i| {
            let t = 99.0 + i as f64 * 0.01;
            let mut c = Cdr::new();
            c.header(t).u32(names.len() as u32);
            names.iter().for_each(|n| {
                c.string(n);
            });
            let qt = arm_at(t, &stamps, &q);
            c.u32(qt.len() as u32);
            qt.iter().for_each(|v| {
                c.f64(*v);
            });
            c.u32(0).u32(0);
            (t, "/joint_states".into(), "sensor_msgs/msg/JointState", c.0)
        })
        .collect();
    for (k, f) in set.frames.iter().enumerate() {
        for (&ci, path) in &f.images {
            let cam = set.cameras[ci].name.as_str();
            if cameras.contains(&cam) {
                let mut c = Cdr::new();
                c.header(stamps[k])
                    .string("png")
                    .bytes(&std::fs::read(path).unwrap());
                let topic = format!("/{cam}/image");
                msgs.push((stamps[k], topic, "sensor_msgs/msg/CompressedImage", c.0));
            }
        }
    }
    write_bag(&dir.join("session.mcap"), msgs);
    let map: String = cameras
        .iter()
        .map(|c| format!("  /{c}/image: {c}\n"))
        .collect();
    std::fs::write(
        dir.join("map.yaml"),
        format!("joints: /joint_states\ncameras:\n{map}"),
    )
    .unwrap();
}

#[test]
fn every_command_in_the_guide_runs() {
    let chapters = chapters();
    assert!(
        chapters.len() >= 8,
        "docs/README.md lists {} chapters",
        chapters.len()
    );
    let (guide, mut skipped) = runnable(&chapters);
    let mut alone = Vec::new();
    for p in pages().into_iter().filter(|p| !chapters.contains(p)) {
        let (commands, s) = runnable(std::slice::from_ref(&p));
        skipped += s;
        if !commands.is_empty() {
            alone.push((rel(&p), commands));
        }
    }
    let total = guide.len() + alone.iter().map(|j| j.1.len()).sum::<usize>();
    let failures: Vec<String> = std::thread::scope(|s| {
        let tour = s.spawn(|| {
            let dir = sandbox("docs/guide");
            write_session_bag(&dir);
            run_in(&dir, "docs/guide", &guide)
        });
        let handles: Vec<_> = alone
            .iter()
            .map(|(name, commands)| s.spawn(move || run_page(name, commands)))
            .collect();
        std::iter::once(tour)
            .chain(handles)
            .filter_map(|h| h.join().unwrap().err())
            .collect()
    });
    if skipped > 0 {
        eprintln!(
            "guide: {skipped} live-camera commands skipped (built without feature `live`; \
             .ci/run runs them with it)"
        );
    }
    eprintln!(
        "guide: {total} commands run: {} in the {} chapters, the rest on {} other pages",
        guide.len(),
        chapters.len(),
        alone.len()
    );
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn no_command_in_the_guide_goes_untested() {
    let mut bad = Vec::new();
    for p in pages() {
        let (_, untested) = parse(&rel(&p), &std::fs::read_to_string(&p).unwrap());
        bad.extend(untested.iter().map(|n| format!("{}:{n}", rel(&p))));
    }
    assert!(
        bad.is_empty(),
        "tagan commands outside `console` blocks (not run by this test): {bad:?}"
    );
}

#[test]
fn every_link_between_pages_resolves() {
    let mut bad = Vec::new();
    for p in pages() {
        let text = std::fs::read_to_string(&p).unwrap();
        for target in links(&text) {
            let file = target.split('#').next().unwrap();
            if file.is_empty() || file.contains("://") || file.starts_with("mailto:") {
                continue;
            }
            if !p.parent().unwrap().join(file).exists() {
                bad.push(format!("{}: {target}", rel(&p)));
            }
        }
    }
    assert!(bad.is_empty(), "links to nothing: {bad:?}");
}

#[test]
fn the_index_lists_every_chapter() {
    let index = std::fs::read_to_string(root().join("docs/README.md")).unwrap();
    let listed: Vec<String> = links(&index);
    for p in pages() {
        let r = rel(&p);
        if r == "README.md" || r == "docs/README.md" || !r.starts_with("docs/") {
            continue;
        }
        let within = r.trim_start_matches("docs/").to_string();
        assert!(
            listed.contains(&within),
            "docs/README.md does not list {within}"
        );
    }
}

/// The targets of Markdown links `[text](target)` in `text`.
fn links(text: &str) -> Vec<String> {
    let mut v = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("](") {
        rest = &rest[i + 2..];
        if let Some(j) = rest.find(')') {
            v.push(rest[..j].to_string());
            rest = &rest[j..];
        }
    }
    v
}

#[test]
fn a_broken_command_fails_the_page() {
    let page = "```console\n$ tagan rig show --no-such-flag\n```\n";
    let (commands, _) = parse("broken.md", page);
    assert_eq!(commands.len(), 1);
    let err = run_page("broken.md", &commands).unwrap_err();
    assert!(
        err.contains("broken.md:2: exit 2, the guide says 0"),
        "{err}"
    );
    // The same command with the exit it gives passes.
    let (commands, _) = parse(
        "broken_expected.md",
        "```console\n$ tagan rig show --no-such-flag   # exit 2\n```\n",
    );
    assert_eq!(commands[0].exit, 2);
    run_page("broken_expected.md", &commands).unwrap();
}

#[test]
fn the_parser_reads_continuations_exits_and_tags() {
    let page = "text\n```console live\n$ tagan a \\\n    --b c   # exit 3\nprinted\n```\n\
                ```sh\ntagan untested\n```\n```console\n$ tagan d &\n```\n\n    tagan indented\n";
    let (commands, untested) = parse("p.md", page);
    assert_eq!(
        commands,
        vec![
            GuideCommand {
                page: "p.md".into(),
                line: 3,
                text: "tagan a \\\n    --b c".into(),
                exit: 3,
                live: true
            },
            GuideCommand {
                page: "p.md".into(),
                line: 11,
                text: "tagan d &".into(),
                exit: 0,
                live: false
            },
        ]
    );
    assert_eq!(untested, vec![8, 14]);
}
