//! `tagan catch --remote ADDR` and `tagan catch --spawn`: the throws on
//! the real clock, the controller a `tagan run` that sees only datagrams
//! and the world `tagan sim robot|stereo|hand` processes
//! (`tagan::sim::remote`).
//!
//! `--spawn` starts all four here on 127.0.0.1 (ports chosen by the
//! system), with the faults asked for, runs the throws and stops them;
//! `--remote ADDR` runs the throws through a world already running (its
//! robot at ADDR), e.g. on other hosts.

use std::io::{BufRead, BufReader, Read};
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStderr, ChildStdout, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::ValueEnum;

use tagan::sim::remote::ThrowOutcome;
use tagan::sim::remote::coordinator::{quit, run_throws};
use tagan::sim::{CatchReport, SimOptions, summarize};

use super::CatchArgs;

/// The remote throws' options of `tagan catch`.
#[derive(clap::Args, Debug, Clone)]
#[command(next_help_heading = "Throws on the real clock")]
pub struct RemoteArgs {
    /// Run the throws through a world already running: its robot
    /// (`tagan sim robot --listen`) at this address.
    #[arg(long, conflicts_with_all = ["study", "plot"])]
    pub remote: Option<SocketAddr>,
    /// Start `tagan run` and the world's three processes here on
    /// 127.0.0.1 and run the throws through them in real time.
    #[arg(long, conflicts_with_all = ["remote", "study", "plot"])]
    pub spawn: bool,
    /// With --spawn: fraction of vision datagrams dropped.
    #[arg(long, default_value_t = 0.0, requires = "spawn")]
    pub vision_drop: f64,
    /// With --spawn: fraction of vision datagrams sent twice.
    #[arg(long, default_value_t = 0.0, requires = "spawn")]
    pub vision_duplicate: f64,
    /// With --spawn: fraction of vision datagrams held back by up to 5 ms.
    #[arg(long, default_value_t = 0.0, requires = "spawn")]
    pub vision_reorder: f64,
    /// With --spawn: kill and restart the stereo vision sender this long
    /// after each launch (s).
    #[arg(long, requires = "spawn")]
    pub restart_stereo_after: Option<f64>,
    /// With --spawn: garbage datagrams a second on the controller's port
    /// (random bytes, truncated, wrong version).
    #[arg(long, default_value_t = 0.0, requires = "spawn")]
    pub garbage_per_s: f64,
    /// With --spawn: the robot sends no joint state from this long after
    /// each launch (s) until the throw ends.
    #[arg(long, requires = "spawn")]
    pub robot_silent_after: Option<f64>,
    /// With --spawn: `tagan run --realtime` (SCHED_FIFO if allowed).
    #[arg(long, requires = "spawn")]
    pub realtime_loop: bool,
    /// With --spawn: write the loop's statistics (`tagan run
    /// --stats-json`) here.
    #[arg(long, requires = "spawn")]
    pub loop_stats: Option<PathBuf>,
    /// With --spawn: the processes' shared clock (`tagan run --clock`).
    #[arg(long, value_enum, default_value = "monotonic")]
    pub clock: tagan::realtime::clock::TimeBase,
}

/// Homing and arming before a launch (the robot's defaults; s).
const BEFORE_LAUNCH_S: f64 = 0.35;

/// What a remote run gives: the table, the outcomes, the loop's printout.
pub struct RemoteRun {
    pub report: CatchReport,
    pub outcomes: Vec<ThrowOutcome>,
    pub loop_output: Vec<String>,
    pub loop_stats: Option<serde_json::Value>,
}

/// Through a world already running.
pub fn through(robot: SocketAddr, opts: &SimOptions) -> Result<RemoteRun> {
    let outcomes = run_throws(robot, 0..opts.trials, per_throw(opts), |_, _| {})?;
    Ok(finish(outcomes, Vec::new(), None))
}

fn per_throw(opts: &SimOptions) -> Duration {
    Duration::from_secs_f64(opts.duration_s + BEFORE_LAUNCH_S + 3.0)
}

fn finish(
    outcomes: Vec<ThrowOutcome>,
    loop_output: Vec<String>,
    loop_stats: Option<serde_json::Value>,
) -> RemoteRun {
    let results: Vec<_> = outcomes.iter().map(ThrowOutcome::trial_result).collect();
    RemoteRun {
        report: summarize(&results),
        outcomes,
        loop_output,
        loop_stats,
    }
}

/// A child process, killed when dropped; its output lines collected.
struct Proc {
    name: &'static str,
    child: Child,
    lines: Arc<Mutex<Vec<String>>>,
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A child's line, named once.
fn prefixed(name: &str, line: &str) -> String {
    if line.starts_with(name) {
        line.to_string()
    } else {
        format!("{name}: {line}")
    }
}

/// Reads lines into `lines` until the pipe closes (a thread).
fn collect(r: impl Read + Send + 'static, name: &'static str, lines: Arc<Mutex<Vec<String>>>) {
    std::thread::spawn(move || {
        for l in BufReader::new(r).lines().map_while(Result::ok) {
            if let Ok(mut v) = lines.lock() {
                v.push(prefixed(name, &l));
            }
        }
    });
}

/// Starts `cmd` and reads the address after `listening on ` from its
/// stdout (or stderr); the rest of its output is collected.
fn start(name: &'static str, mut cmd: Command, addr_on_stderr: bool) -> Result<(Proc, SocketAddr)> {
    cmd.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut child = cmd.spawn().with_context(|| format!("starting {name}"))?;
    let out: ChildStdout = child.stdout.take().context("stdout")?;
    let err: ChildStderr = child.stderr.take().context("stderr")?;
    let lines = Arc::new(Mutex::new(Vec::new()));
    let (first, rest_out, rest_err): (
        Box<dyn Read + Send>,
        Option<ChildStdout>,
        Option<ChildStderr>,
    ) = if addr_on_stderr {
        (Box::new(err), Some(out), None)
    } else {
        (Box::new(out), None, Some(err))
    };
    if let Some(o) = rest_out {
        collect(o, name, lines.clone());
    }
    if let Some(e) = rest_err {
        collect(e, name, lines.clone());
    }
    let mut reader = BufReader::new(first);
    let mut line = String::new();
    let addr = loop {
        line.clear();
        if reader.read_line(&mut line)? == 0 {
            let _ = child.wait();
            let said = lines.lock().map(|v| v.join("\n")).unwrap_or_default();
            bail!("{name} stopped before it listened:\n{said}");
        }
        if let Some(rest) = line.split("listening on ").nth(1) {
            let a = rest.split([',', ' ', '\n']).next().unwrap_or("");
            break a
                .parse::<SocketAddr>()
                .with_context(|| format!("{name} said {line:?}"))?;
        }
        if let Ok(mut v) = lines.lock() {
            v.push(prefixed(name, line.trim_end()));
        }
    };
    collect(reader.into_inner(), name, lines.clone());
    Ok((Proc { name, child, lines }, addr))
}

/// The world's arguments every process of it gets.
fn world_args(args: &CatchArgs, truth: &Path, opts: &SimOptions) -> Vec<String> {
    let clock = args
        .remote_args
        .clock
        .to_possible_value()
        .map(|p| p.get_name().to_string())
        .unwrap_or_default();
    let mut v = vec![
        "--clock".into(),
        clock,
        "--rig".into(),
        args.rig.display().to_string(),
        "--truth".into(),
        truth.display().to_string(),
        "--scenario".into(),
        args.scenario
            .to_possible_value()
            .map(|p| p.get_name().to_string())
            .unwrap_or_default(),
        "--seed".into(),
        opts.seed.to_string(),
        "--hand-frame-loss".into(),
        opts.world.hand.drop.to_string(),
    ];
    if let Some(c) = &args.controller {
        v.extend(["--controller".into(), c.display().to_string()]);
    }
    v
}

fn tagan(sub: &[&str], rest: &[String]) -> Result<Command> {
    let exe = std::env::current_exe().context("finding this program")?;
    let mut c = Command::new(exe);
    c.args(sub).args(rest);
    Ok(c)
}

/// The vision sender of `role` (`stereo` or `hand`).
fn vision(
    role: &'static str,
    world: &[String],
    robot: SocketAddr,
    ctrl: SocketAddr,
    r: &RemoteArgs,
) -> Result<Proc> {
    let mut a = world.to_vec();
    a.extend([
        "--robot".into(),
        robot.to_string(),
        "--to".into(),
        ctrl.to_string(),
        "--drop".into(),
        r.vision_drop.to_string(),
        "--duplicate".into(),
        r.vision_duplicate.to_string(),
        "--reorder".into(),
        r.vision_reorder.to_string(),
    ]);
    Ok(start(role, tagan(&["sim", role], &a)?, false)?.0)
}

/// Everything here: the controller on `bundle` with the options' settings,
/// the world on `truth`, the faults of `args.remote`.
pub fn spawned(
    args: &CatchArgs,
    bundle: &Path,
    truth: &Path,
    opts: &SimOptions,
) -> Result<RemoteRun> {
    let r = &args.remote_args;
    let dir = std::env::temp_dir().join(format!("tagan-catch-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let settings = dir.join("controller.yaml");
    std::fs::write(&settings, opts.controller.to_yaml(args.scenario.preset()))?;
    let stats = r
        .loop_stats
        .clone()
        .unwrap_or_else(|| dir.join("stats.json"));
    let world = world_args(args, truth, opts);

    let mut ra = world.clone();
    ra.extend(["--listen".into(), "127.0.0.1:0".into()]);
    if let Some(s) = r.robot_silent_after {
        ra.extend(["--silent-after".into(), s.to_string()]);
    }
    let (robot, robot_addr) = start("robot", tagan(&["sim", "robot"], &ra)?, false)?;

    let mut ca: Vec<String> = vec![
        "--clock".into(),
        world[1].clone(),
        "--rig".into(),
        args.rig.display().to_string(),
        "--bundle".into(),
        bundle.display().to_string(),
        "--controller".into(),
        settings.display().to_string(),
        "--listen".into(),
        "127.0.0.1:0".into(),
        "--robot".into(),
        robot_addr.to_string(),
        "--stats-json".into(),
        stats.display().to_string(),
    ];
    if r.realtime_loop {
        ca.push("--realtime".into());
    }
    let (ctrl, ctrl_addr) = start("tagan run", tagan(&["run"], &ca)?, true)?;
    let mut stereo = Some(vision("stereo", &world, robot_addr, ctrl_addr, r)?);
    let hand = vision("hand", &world, robot_addr, ctrl_addr, r)?;
    // The senders subscribe; the controller meets the arm.
    std::thread::sleep(Duration::from_millis(500));

    let stop = Arc::new(AtomicBool::new(false));
    let garbage =
        (r.garbage_per_s > 0.0).then(|| spawn_garbage(ctrl_addr, r.garbage_per_s, stop.clone()));
    let mut restarted_in: Option<usize> = None;
    let mut restart_error: Option<anyhow::Error> = None;
    let result = run_throws(
        robot_addr,
        0..opts.trials,
        per_throw(opts),
        |trial, elapsed| {
            let Some(after) = r.restart_stereo_after else {
                return;
            };
            if restarted_in != Some(trial) && elapsed.as_secs_f64() >= BEFORE_LAUNCH_S + after {
                restarted_in = Some(trial);
                stereo = None; // killed (Drop)
                match vision("stereo", &world, robot_addr, ctrl_addr, r) {
                    Ok(p) => stereo = Some(p),
                    Err(e) => restart_error = Some(e),
                }
            }
        },
    );
    stop.store(true, Ordering::Relaxed);
    if let Some(g) = garbage {
        let _ = g.join();
    }
    quit(robot_addr);
    let loop_output = stop_controller(ctrl)?;
    let _ = (robot, hand, stereo);
    if let Some(e) = restart_error {
        return Err(e.context("restarting the stereo sender"));
    }
    let outcomes = result?;
    let loop_stats = std::fs::read_to_string(&stats)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    if r.loop_stats.is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    }
    Ok(finish(outcomes, loop_output, loop_stats))
}

/// SIGTERM to `tagan run` (it stops its loop, writes its statistics),
/// then its printout.
fn stop_controller(mut p: Proc) -> Result<Vec<String>> {
    // SAFETY: kill(2) on our own child's pid has no memory preconditions.
    unsafe {
        libc::kill(p.child.id() as libc::pid_t, libc::SIGTERM);
    }
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(5) {
        if let Some(status) = p.child.try_wait()? {
            if !status.success() {
                bail!("tagan run ended with {status}");
            }
            std::thread::sleep(Duration::from_millis(100));
            let lines = p.lines.lock().map(|v| v.clone()).unwrap_or_default();
            return Ok(lines);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    bail!("{} did not stop within 5 s of SIGTERM", p.name)
}

/// Sends garbage datagrams to `to` at `per_s` until `stop`: random bytes
/// of random length, truncated centroids, centroids of another version.
fn spawn_garbage(
    to: SocketAddr,
    per_s: f64,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let Ok(sock) = UdpSocket::bind("127.0.0.1:0") else {
            return 0;
        };
        let mut x: u64 = 0x2545_F491_4F6C_DD1D;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let valid = tagan::controller::wire::Centroid::new(
            99,
            0,
            tagan::controller::wire::CameraId::Hand(0),
            0.0,
            [1.0, 1.0],
            1.0,
            tagan::controller::wire::Centroid::FOUND,
        );
        let valid = valid.as_bytes().to_vec();
        let start = Instant::now();
        let mut sent = 0u64;
        while !stop.load(Ordering::Relaxed) {
            let due = (start.elapsed().as_secs_f64() * per_s) as u64;
            while sent < due {
                let mut b = [0u8; 200];
                let n = match sent % 3 {
                    0 => {
                        let n = (next() % 200) as usize;
                        for v in &mut b[..n] {
                            *v = next() as u8;
                        }
                        n
                    }
                    1 => {
                        let n = (next() % valid.len() as u64) as usize;
                        b[..n].copy_from_slice(&valid[..n]);
                        n
                    }
                    _ => {
                        b[..valid.len()].copy_from_slice(&valid);
                        b[4] = 1; // version 1
                        valid.len()
                    }
                };
                let _ = sock.send_to(&b[..n], to);
                sent += 1;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        sent
    })
}
