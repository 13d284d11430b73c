//! `tagan sim robot|stereo|hand`: the simulated world's processes on the
//! real clock, talking to a `tagan run` over UDP (`tagan::sim::remote`).
//! Each prints `listening on ADDR` as its first line.

use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result, bail};

use tagan::bundle::Bundle;
use tagan::realtime::clock::{TimeBase, use_time_base};
use tagan::realtime::faults::Faults;
use tagan::rig::Rig;
use tagan::sim::remote::robot::{RobotOptions, bind_robot, run_robot};
use tagan::sim::remote::vision::{VisionOptions, VisionRole, run_vision};
use tagan::sim::sensors::World;
use tagan::sim::{Scenario, SimOptions};

/// Arguments of `tagan sim`.
#[derive(clap::Args)]
pub struct SimArgs {
    /// Which process.
    #[command(subcommand)]
    pub role: SimRole,
}

/// The world's processes.
#[derive(clap::Subcommand)]
pub enum SimRole {
    /// The robot: the true arm at 1 kHz tracking the commands, its joint
    /// states to the controller; it runs the throws `tagan catch --remote`
    /// asks for.
    Robot(RobotArgs),
    /// The stereo pair's vision PC: centroids to the controller.
    Stereo(VisionArgs),
    /// The hand cameras' vision PC: centroids to the controller.
    Hand(VisionArgs),
}

/// What every process of one world must agree on.
#[derive(clap::Args, Clone, Debug)]
pub struct WorldArgs {
    /// Rig: a folder holding rig.yaml, or a bundled rig's name.
    #[arg(long, default_value = tagan::rig::DEFAULT_RIG)]
    pub rig: PathBuf,
    /// The true calibration the world is imaged with.
    #[arg(long)]
    pub truth: PathBuf,
    /// The throw (as `tagan catch --scenario`).
    #[arg(long, value_enum, default_value = "paper")]
    pub scenario: Scenario,
    /// Seed: throw i is drawn from (seed, i), as in `tagan catch`.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The controller's settings file (its palm orientation decides the
    /// start pose and the catch's normal).
    #[arg(long)]
    pub controller: Option<PathBuf>,
    /// Fraction of hand-camera frames lost (default 0.05).
    #[arg(long)]
    pub hand_frame_loss: Option<f64>,
    /// The shared clock (as `tagan run --clock`).
    #[arg(long, value_enum, default_value = "monotonic")]
    pub clock: TimeBase,
}

/// Arguments of `tagan sim robot`.
#[derive(clap::Args)]
pub struct RobotArgs {
    #[command(flatten)]
    pub world: WorldArgs,
    /// Commands from the controller and requests arrive here (port 0: any).
    #[arg(long, default_value = "127.0.0.1:47010")]
    pub listen: SocketAddr,
    /// Where the joint states go (default: whoever sends the first
    /// command, i.e. `tagan run --robot` pointed here).
    #[arg(long)]
    pub to: Option<SocketAddr>,
    /// Fault: in every throw, send no joint state from this long after the
    /// launch (s) until the throw ends.
    #[arg(long)]
    pub silent_after: Option<f64>,
}

/// Arguments of `tagan sim stereo` and `tagan sim hand`.
#[derive(clap::Args)]
pub struct VisionArgs {
    #[command(flatten)]
    pub world: WorldArgs,
    /// The robot process (`tagan sim robot --listen`).
    #[arg(long, default_value = "127.0.0.1:47010")]
    pub robot: SocketAddr,
    /// The controller (`tagan run --listen`).
    #[arg(long, default_value = "127.0.0.1:47000")]
    pub to: SocketAddr,
    /// This sender's own address (port 0: any).
    #[arg(long, default_value = "127.0.0.1:0")]
    pub listen: SocketAddr,
    /// Fault: fraction of centroid datagrams dropped.
    #[arg(long, default_value_t = 0.0)]
    pub drop: f64,
    /// Fault: fraction sent twice.
    #[arg(long, default_value_t = 0.0)]
    pub duplicate: f64,
    /// Fault: fraction held back by up to --reorder-ms (overtaken by later
    /// ones).
    #[arg(long, default_value_t = 0.0)]
    pub reorder: f64,
    /// The longest hold-back of a reordered datagram (ms).
    #[arg(long, default_value_t = 5.0)]
    pub reorder_ms: f64,
    /// Stop after this long without a word from the robot (s).
    #[arg(long, default_value_t = 10.0)]
    pub idle_limit: f64,
}

/// The world of these arguments: the rig, the true cameras, the options.
pub fn world_of(w: &WorldArgs) -> Result<(Rig, World, SimOptions)> {
    use_time_base(w.clock);
    let rig = Rig::load(&w.rig)?;
    let truth = Bundle::load(&w.truth, &rig)?;
    let mut opts = SimOptions {
        seed: w.seed,
        ..SimOptions::scenario(w.scenario)
    };
    if let Some((file, _)) = super::config::settings_for(w.controller.as_deref(), &rig, None)? {
        opts.controller = file.config;
    }
    if let Some(loss) = w.hand_frame_loss {
        if !(0.0..=1.0).contains(&loss) {
            bail!("--hand-frame-loss {loss}: a fraction in [0, 1]");
        }
        opts.world.hand.drop = loss;
    }
    let world = World::from_truth(&rig, &truth, &opts)
        .with_context(|| format!("the world of {}", w.truth.display()))?;
    Ok((rig, world, opts))
}

/// Says where a process listens, first line, flushed (a parent reads it).
fn say_listening(what: &str, addr: SocketAddr) -> Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "tagan sim {what}: listening on {addr}")?;
    out.flush()?;
    Ok(())
}

/// Runs the process.
pub fn run(args: &SimArgs) -> Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    match &args.role {
        SimRole::Robot(a) => {
            let (rig, world, opts) = world_of(&a.world)?;
            let mut ro = RobotOptions::new(a.listen);
            ro.controller = a.to;
            ro.silent_after_s = a.silent_after;
            let sock = bind_robot(&ro)?;
            say_listening("robot", sock.local_addr()?)?;
            let n = run_robot(&rig, &world, &opts, &ro, sock, &stop)?;
            println!("tagan sim robot: {n} throws judged");
        }
        SimRole::Stereo(a) => vision(a, VisionRole::Stereo, &stop)?,
        SimRole::Hand(a) => vision(a, VisionRole::Hand, &stop)?,
    }
    Ok(())
}

fn vision(a: &VisionArgs, role: VisionRole, stop: &AtomicBool) -> Result<()> {
    let (rig, world, opts) = world_of(&a.world)?;
    let vo = VisionOptions {
        role,
        world: a.robot,
        controller: a.to,
        faults: Faults {
            drop: a.drop,
            duplicate: a.duplicate,
            reorder: a.reorder,
            delay_max_s: a.reorder_ms * 1e-3,
        },
    };
    vo.faults
        .check()
        .map_err(|e| anyhow::anyhow!("the faults: {e}"))?;
    let sock = tagan::sim::remote::bind_socket(a.listen)?;
    let name = match role {
        VisionRole::Stereo => "stereo",
        VisionRole::Hand => "hand",
    };
    say_listening(name, sock.local_addr()?)?;
    let r = run_vision(&rig, &world, &opts, &vo, sock, stop, a.idle_limit)?;
    println!("tagan sim {name}: {}", serde_json::to_string(&r)?);
    Ok(())
}
