//! `tagan run`: the catch controller on the real clock, datagrams in and
//! commands out (`tagan_runtime::realtime::serve`, wire format in
//! `docs/reference/wire.md`).

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result};

use tagan::bundle::Bundle;
use tagan::controller::{CatchController, ControllerConfig, ControllerFile};
use tagan::realtime::clock::{TimeBase, go_realtime, use_time_base};
use tagan::realtime::serve::{LoopReport, ServeOptions, Server};
use tagan::rig::Rig;

/// Arguments of `tagan run`.
#[derive(clap::Args)]
pub struct RunArgs {
    /// Rig: a folder holding rig.yaml, or a bundled rig's name.
    #[arg(long, default_value = tagan::rig::DEFAULT_RIG)]
    pub rig: PathBuf,
    /// The calibration bundle the controller uses.
    #[arg(long)]
    pub bundle: PathBuf,
    /// The controller's settings file (default: the rig folder's
    /// controller.yaml if there is one, else the defaults).
    #[arg(long)]
    pub controller: Option<PathBuf>,
    /// Where vision and robot datagrams arrive (UDP).
    #[arg(long, default_value = "127.0.0.1:47000")]
    pub listen: SocketAddr,
    /// Where the commands go (UDP); none: computed, not sent.
    #[arg(long)]
    pub robot: Option<SocketAddr>,
    /// Ticks per second.
    #[arg(long, default_value_t = 1000.0)]
    pub rate_hz: f64,
    /// Stop after this many seconds (default: at SIGINT / SIGTERM).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Robot state older than this holds the arm (ms).
    #[arg(long, default_value_t = 20.0)]
    pub robot_timeout_ms: f64,
    /// Write the loop's statistics as JSON here on exit.
    #[arg(long)]
    pub stats_json: Option<PathBuf>,
    /// Ask for SCHED_FIFO (priority 80), mlockall and core 1; what the
    /// system refuses is said, and the loop runs without it.
    #[arg(long)]
    pub realtime: bool,
    /// The shared clock of every time on the wire: `monotonic` (every
    /// process on this host) or `realtime` (several hosts, PTP / chrony;
    /// docs/reference/wire.md).
    #[arg(long, value_enum, default_value = "monotonic")]
    pub clock: TimeBase,
}

/// Loads, runs until stopped, prints the statistics.
pub fn run(args: &RunArgs) -> Result<()> {
    use_time_base(args.clock);
    let rig = Rig::load(&args.rig)?;
    let bundle = Bundle::load(&args.bundle, &rig)?;
    let cfg = match args
        .controller
        .clone()
        .or_else(|| ControllerFile::beside(&rig))
    {
        Some(p) => {
            let f = ControllerFile::load(&p)?;
            f.check(&rig, Some(&bundle))?;
            f.config
        }
        None => ControllerConfig::default(),
    };
    let dof = bundle.arm(&rig).dof();
    let ctl = CatchController::new(&rig, &bundle, cfg)?;
    let mut opts = ServeOptions::new(args.listen);
    opts.robot = args.robot;
    opts.rate_hz = args.rate_hz;
    opts.duration_s = args.duration;
    opts.robot_timeout_s = args.robot_timeout_ms * 1e-3;
    let server = Server::new(ctl, dof, opts)?;
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, stop.clone()).context("installing the stop signals")?;
    }
    if args.realtime {
        let g = go_realtime(80, Some(1));
        for r in &g.refused {
            eprintln!("tagan run: real-time refused: {r}; running without it");
        }
        let granted: Vec<&str> = [
            (g.fifo, "SCHED_FIFO 80"),
            (g.locked, "memory locked"),
            (g.pinned, "pinned to core 1"),
        ]
        .iter()
        .filter_map(|(ok, what)| ok.then_some(*what))
        .collect();
        if !granted.is_empty() {
            eprintln!("tagan run: real-time granted: {}", granted.join(", "));
        }
    }
    eprintln!(
        "tagan run: listening on {}, {} Hz{}",
        server.local_addr()?,
        args.rate_hz,
        args.robot
            .map_or(", no robot address: commands not sent".into(), |r| format!(
                ", commands to {r}"
            ))
    );
    let report = server.run(&stop);
    print_report(&report);
    if let Some(p) = &args.stats_json {
        let text = serde_json::to_string_pretty(&report)?;
        tagan::fsutil::write_atomic(p, text.as_bytes())
            .with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}

fn print_report(r: &LoopReport) {
    let us = |s: f64| s * 1e6;
    println!(
        "{} ticks, {} deadline misses; period p50 {:.1} p99 {:.1} p99.9 {:.1} max {:.1} us; step p50 {:.1} p99 {:.1} max {:.1} us",
        r.ticks,
        r.deadline_misses,
        us(r.period.p50_s),
        us(r.period.p99_s),
        us(r.period.p999_s),
        us(r.period.max_s),
        us(r.step.p50_s),
        us(r.step.p99_s),
        us(r.step.max_s)
    );
    println!(
        "datagrams: {} received, {} accepted, dropped {:?}; {} ticks held (no fresh robot state); {} commands sent",
        r.received, r.accepted, r.dropped, r.held_ticks, r.commands_sent
    );
    let ms = |s: &tagan::realtime::stats::Summary| {
        format!("p50 {:.2} p99 {:.2}", s.p50_s * 1e3, s.p99_s * 1e3)
    };
    println!(
        "data age when used (ms): robot {}, stereo {}, hand {}; exposure to command (ms): stereo {}, hand {}",
        ms(&r.robot_age),
        ms(&r.stereo_age),
        ms(&r.hand_age),
        ms(&r.stereo_latency),
        ms(&r.hand_latency)
    );
    for s in &r.senders {
        println!(
            "  sender {}: {} accepted, {} repeated, {} restarts, age {} ms",
            s.sender,
            s.accepted,
            s.repeated,
            s.restarts,
            ms(&s.age)
        );
    }
    println!(
        "phases waiting/tracking/catching {:?}; {} ticks following a homing arm; the controller refused {:?}",
        r.phase_ticks, r.homing_ticks, r.rejected
    );
}
