//! The monotonic clock, absolute-deadline sleeping and real-time
//! scheduling, through libc (`clock_gettime`, `clock_nanosleep` with
//! `TIMER_ABSTIME`, `sched_setscheduler`, `mlockall`,
//! `sched_setaffinity`): a sleep to an absolute deadline does not drift by
//! the loop's own work, as a relative sleep would. (libc rather than `nix`:
//! it is already a dependency, and these are five calls.)

use std::sync::atomic::{AtomicBool, Ordering};

/// The shared clock of a process's times (`docs/reference/wire.md`, time base).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum TimeBase {
    /// `CLOCK_MONOTONIC`, seconds since boot: every process on one host.
    #[default]
    Monotonic,
    /// `CLOCK_REALTIME`, seconds since 1970 UTC: processes on several
    /// hosts whose clocks PTP or chrony keep together.
    Realtime,
}

static REALTIME: AtomicBool = AtomicBool::new(false);

/// Sets the process's clock for [`now_s`] and [`sleep_until`] (once, at
/// start-up, before any time is read).
pub fn use_time_base(base: TimeBase) {
    REALTIME.store(base == TimeBase::Realtime, Ordering::Relaxed);
}

/// The process's clock ([`use_time_base`]).
pub fn time_base() -> TimeBase {
    if REALTIME.load(Ordering::Relaxed) {
        TimeBase::Realtime
    } else {
        TimeBase::Monotonic
    }
}

#[cfg(unix)]
fn clock_id() -> libc::clockid_t {
    match time_base() {
        TimeBase::Monotonic => libc::CLOCK_MONOTONIC,
        TimeBase::Realtime => libc::CLOCK_REALTIME,
    }
}

/// Seconds on the process's clock: `CLOCK_MONOTONIC` (one host) unless
/// [`use_time_base`] chose `CLOCK_REALTIME` (several hosts).
#[cfg(unix)]
pub fn now_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid out pointer; both clocks always exist on Linux.
    unsafe { libc::clock_gettime(clock_id(), &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Sleeps until `deadline_s` on the process's clock (returns at once if
/// it has passed), resuming after signals. (On `CLOCK_REALTIME` a step of
/// the clock moves the wake-up with it: the clock daemons are set to slew,
/// `docs/reference/wire.md`.)
#[cfg(unix)]
pub fn sleep_until(deadline_s: f64) {
    if !deadline_s.is_finite() || deadline_s <= 0.0 {
        return;
    }
    let sec = deadline_s.floor();
    let ts = libc::timespec {
        tv_sec: sec as libc::time_t,
        tv_nsec: ((deadline_s - sec) * 1e9).min(999_999_999.0) as libc::c_long,
    };
    loop {
        // SAFETY: a valid timespec; no remaining-time out pointer with
        // TIMER_ABSTIME.
        let r = unsafe {
            libc::clock_nanosleep(clock_id(), libc::TIMER_ABSTIME, &ts, std::ptr::null_mut())
        };
        if r != libc::EINTR {
            return;
        }
    }
}

/// What the system granted when asked for real-time scheduling.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Granted {
    /// SCHED_FIFO at the asked priority.
    pub fifo: bool,
    /// Memory locked (`mlockall`), so the loop never pages.
    pub locked: bool,
    /// Pinned to the asked core.
    pub pinned: bool,
    /// Why each refused part was refused (the errno text), for the user.
    pub refused: Vec<String>,
}

/// Asks for SCHED_FIFO at `priority` (1-99), `mlockall`, and the core
/// `core` for the calling thread, each on its own: whatever the system
/// refuses (no rtprio limit, no root, no such core) is said in
/// [`Granted::refused`] and the rest still applies.
#[cfg(target_os = "linux")]
pub fn go_realtime(priority: i32, core: Option<usize>) -> Granted {
    let mut g = Granted::default();
    let errno = || std::io::Error::last_os_error().to_string();
    let param = libc::sched_param {
        sched_priority: priority.clamp(1, 99),
    };
    // SAFETY: this thread (0), a valid sched_param.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
        g.fifo = true;
    } else {
        g.refused.push(format!(
            "SCHED_FIFO priority {}: {} (needs root, CAP_SYS_NICE or an rtprio limit in /etc/security/limits.conf)",
            param.sched_priority,
            errno()
        ));
    }
    // SAFETY: flags only.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        g.locked = true;
    } else {
        g.refused.push(format!(
            "mlockall: {} (needs root or a memlock limit)",
            errno()
        ));
    }
    if let Some(core) = core {
        // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET within it.
        let ok = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            if core < 8 * std::mem::size_of::<libc::cpu_set_t>() {
                libc::CPU_SET(core, &mut set);
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
            } else {
                false
            }
        };
        if ok {
            g.pinned = true;
        } else {
            g.refused.push(format!("pin to core {core}: {}", errno()));
        }
    }
    g
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The clock advances, and a sleep to an absolute deadline 2 ms ahead
    /// ends after it (never before) and, on a loaded 2-core machine, not
    /// 50 ms late; a deadline in the past returns at once.
    #[test]
    fn sleeping_to_an_absolute_deadline_ends_after_it() {
        let t0 = now_s();
        for k in 1..=20 {
            let deadline = t0 + k as f64 * 2e-3;
            sleep_until(deadline);
            let late = now_s() - deadline;
            assert!(late >= -1e-6, "woke {late} s before the deadline");
            assert!(late < 0.05, "woke {late} s after the deadline");
        }
        let t = now_s();
        sleep_until(t - 1.0);
        sleep_until(f64::NAN);
        assert!(now_s() - t < 0.01);
    }

    #[cfg(target_os = "linux")]
    /// Asking for real time says what was refused instead of failing: as
    /// an unprivileged user every part is refused with a reason; as root
    /// (or with rtprio) it is granted. Either way the call returns.
    #[test]
    fn asking_for_real_time_says_what_the_system_refused() {
        let g = go_realtime(10, Some(0));
        assert_eq!(
            g.refused.len(),
            [g.fifo, g.locked, g.pinned].iter().filter(|x| !**x).count()
        );
        for r in &g.refused {
            assert!(!r.is_empty());
        }
        // Back to normal scheduling for the other tests on this thread.
        let param = libc::sched_param { sched_priority: 0 };
        // SAFETY: this thread, a valid sched_param.
        unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) };
        // SAFETY: no arguments.
        unsafe { libc::munlockall() };
    }
}
