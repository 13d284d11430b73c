//! The coordinator of remote throws (`tagan catch --remote`): asks the
//! robot process for throw after throw and collects what it judged.

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use super::{RemoteError, SimMessage, ThrowOutcome, parse};

/// Runs throws `trials` one after the other through the robot at `robot`,
/// waiting at most `per_throw` for each outcome; `during(trial, elapsed)`
/// is called every 50 ms or so while a throw runs (a fault to inject, a
/// progress line).
pub fn run_throws(
    robot: SocketAddr,
    trials: std::ops::Range<usize>,
    per_throw: Duration,
    mut during: impl FnMut(usize, Duration),
) -> Result<Vec<ThrowOutcome>, RemoteError> {
    let local = tagan_runtime::realtime::local_for(robot);
    let sock = UdpSocket::bind(local).map_err(|source| RemoteError::Socket {
        what: format!("binding {local}"),
        source,
    })?;
    sock.set_read_timeout(Some(Duration::from_millis(50)))
        .map_err(|source| RemoteError::Socket {
            what: "read timeout".into(),
            source,
        })?;
    let mut out = Vec::with_capacity(trials.len());
    for trial in trials {
        out.push(one_throw(&sock, robot, trial, per_throw, &mut during)?);
    }
    Ok(out)
}

/// Asks for throw `trial` and waits for its outcome.
fn one_throw(
    sock: &UdpSocket,
    robot: SocketAddr,
    trial: usize,
    per_throw: Duration,
    during: &mut impl FnMut(usize, Duration),
) -> Result<ThrowOutcome, RemoteError> {
    super::send(sock, robot, &SimMessage::Throw { trial });
    let start = Instant::now();
    let mut buf = [0u8; 8192];
    while start.elapsed() < per_throw {
        during(trial, start.elapsed());
        let Ok((n, _)) = sock.recv_from(&mut buf) else {
            continue;
        };
        if let Some(SimMessage::Outcome(o)) = parse(&buf[..n])
            && o.trial == trial
        {
            return Ok(o);
        }
    }
    Err(RemoteError::Peer(format!(
        "throw {trial}: no outcome from the robot at {robot} within {:.1} s",
        per_throw.as_secs_f64()
    )))
}

/// Asks the robot to stop (it tells its vision senders).
pub fn quit(robot: SocketAddr) {
    if let Ok(s) = UdpSocket::bind(tagan_runtime::realtime::local_for(robot)) {
        super::send(&s, robot, &SimMessage::Quit);
    }
}
