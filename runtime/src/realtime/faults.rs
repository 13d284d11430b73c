//! Faults a network puts on datagrams, made on purpose: a sender's
//! datagrams dropped, sent twice, or held back and sent late (reordered),
//! each with its probability, from a seeded generator. What the fault
//! tests of `tagan run` put between a sender and the controller.

use std::net::{SocketAddr, UdpSocket};

/// Most datagrams held back at once (more are sent on time).
const MAX_HELD: usize = 64;
/// Largest datagram held back (every wire kind is smaller).
const HELD_BYTES: usize = 256;

/// The faults' probabilities (each in [0, 1]) and the longest delay of a
/// reordered datagram.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Faults {
    /// A datagram is not sent.
    pub drop: f64,
    /// A datagram is sent twice.
    pub duplicate: f64,
    /// A datagram is held back by a uniform delay up to `delay_max_s`
    /// (datagrams sent meanwhile overtake it).
    pub reorder: f64,
    /// The longest hold-back (s).
    pub delay_max_s: f64,
}

impl Faults {
    /// `Err` naming the first probability outside [0, 1] or a negative or
    /// non-finite delay.
    pub fn check(&self) -> Result<(), String> {
        for (name, p) in [
            ("drop", self.drop),
            ("duplicate", self.duplicate),
            ("reorder", self.reorder),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(format!("{name} = {p}: a probability in [0, 1]"));
            }
        }
        if !(self.delay_max_s.is_finite() && self.delay_max_s >= 0.0) {
            return Err(format!(
                "delay_max_s = {}: finite and >= 0",
                self.delay_max_s
            ));
        }
        Ok(())
    }

    /// No fault at all.
    pub fn none(&self) -> bool {
        self.drop == 0.0 && self.duplicate == 0.0 && self.reorder == 0.0
    }
}

/// What a [`FaultySender`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct FaultCounts {
    /// Datagrams given to it.
    pub offered: u64,
    /// Dropped.
    pub dropped: u64,
    /// Sent twice.
    pub duplicated: u64,
    /// Held back and sent late.
    pub delayed: u64,
}

/// A socket's sends through [`Faults`] (xorshift64, seeded: the same seed
/// gives the same faults). Allocates only in [`FaultySender::new`].
pub struct FaultySender {
    faults: Faults,
    state: u64,
    held: Vec<(f64, SocketAddr, usize, [u8; HELD_BYTES])>,
    counts: FaultCounts,
}

impl FaultySender {
    /// Faults from `seed` (any value; 0 is remapped).
    pub fn new(faults: Faults, seed: u64) -> FaultySender {
        FaultySender {
            faults,
            state: seed.max(1).wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1,
            held: Vec::with_capacity(MAX_HELD),
            counts: FaultCounts::default(),
        }
    }

    /// A uniform draw in [0, 1).
    fn uniform(&mut self) -> f64 {
        self.state ^= self.state << 13;
        self.state ^= self.state >> 7;
        self.state ^= self.state << 17;
        (self.state >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Sends `bytes` to `to` at `now` (s), with the faults; also sends the
    /// held datagrams that are due.
    pub fn send(&mut self, sock: &UdpSocket, to: SocketAddr, bytes: &[u8], now: f64) {
        self.counts.offered += 1;
        if self.uniform() < self.faults.drop {
            self.counts.dropped += 1;
        } else if bytes.len() <= HELD_BYTES
            && self.held.len() < MAX_HELD
            && self.uniform() < self.faults.reorder
        {
            let mut b = [0u8; HELD_BYTES];
            b[..bytes.len()].copy_from_slice(bytes);
            let due = now + self.uniform() * self.faults.delay_max_s;
            self.held.push((due, to, bytes.len(), b));
            self.counts.delayed += 1;
        } else {
            let _ = sock.send_to(bytes, to);
            if self.uniform() < self.faults.duplicate {
                let _ = sock.send_to(bytes, to);
                self.counts.duplicated += 1;
            }
        }
        self.flush(sock, now);
    }

    /// Sends the held datagrams due by `now`.
    pub fn flush(&mut self, sock: &UdpSocket, now: f64) {
        let mut k = 0;
        while k < self.held.len() {
            if self.held[k].0 <= now {
                let (_, to, n, b) = self.held.swap_remove(k);
                let _ = sock.send_to(&b[..n], to);
            } else {
                k += 1;
            }
        }
    }

    /// The earliest time a held datagram is due.
    pub fn next_due(&self) -> Option<f64> {
        self.held.iter().map(|h| h.0).min_by(f64::total_cmp)
    }

    /// What it did so far.
    pub fn counts(&self) -> FaultCounts {
        self.counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Over loopback: the drop, duplicate and delay rates are what was
    /// asked (binomial 4-sigma bands), delayed datagrams arrive after
    /// later ones and no later than the longest delay, and the same seed
    /// gives the same faults.
    #[test]
    fn faults_happen_at_their_rates_and_reorder_within_the_delay() {
        let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
        rx.set_nonblocking(true).unwrap();
        let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
        let to = rx.local_addr().unwrap();
        let f = Faults {
            drop: 0.3,
            duplicate: 0.05,
            reorder: 0.05,
            delay_max_s: 0.005,
        };
        f.check().unwrap();
        let n = 4000u64;
        let mut s = FaultySender::new(f, 42);
        let mut got = Vec::new();
        let mut buf = [0u8; 16];
        let drain = |got: &mut Vec<u64>, buf: &mut [u8; 16]| {
            while let Ok(k) = rx.recv(buf) {
                assert_eq!(k, 8);
                got.push(u64::from_le_bytes(buf[..8].try_into().unwrap()));
            }
        };
        for i in 0..n {
            // Logical time: 0.1 ms per datagram.
            s.send(&tx, to, &i.to_le_bytes(), i as f64 * 1e-4);
            if i % 50 == 0 {
                drain(&mut got, &mut buf);
            }
        }
        s.flush(&tx, f64::INFINITY);
        std::thread::sleep(std::time::Duration::from_millis(50));
        drain(&mut got, &mut buf);
        let c = s.counts();
        assert_eq!(c.offered, n);
        let band = |p: f64, k: u64| {
            let (mean, sd) = (p * n as f64, (p * (1.0 - p) * n as f64).sqrt());
            assert!(
                (k as f64 - mean).abs() < 4.0 * sd,
                "{k} vs {mean:.0} +- {sd:.0}"
            );
        };
        band(0.3, c.dropped);
        // Duplicates and delays draw from the datagrams not dropped.
        band(0.7 * 0.05, c.delayed);
        band(0.7 * 0.95 * 0.05, c.duplicated);
        assert_eq!(
            got.len() as u64,
            n - c.dropped + c.duplicated,
            "every datagram not dropped arrives (loopback)"
        );
        // A delayed datagram arrives after later ones, at most 5 ms (50
        // datagrams) late.
        let late = got.windows(2).filter(|w| w[1] < w[0]).count();
        assert!(late as u64 >= c.delayed / 2, "{late} vs {}", c.delayed);
        let mut newest = 0;
        for &g in &got {
            newest = newest.max(g);
            assert!(newest - g <= 51, "{g} arrived after {newest}");
        }
        let mut again = FaultySender::new(f, 42);
        for i in 0..n {
            again.send(&tx, to, &i.to_le_bytes(), i as f64 * 1e-4);
        }
        assert_eq!(again.counts(), c);
        assert!(
            Faults { drop: 1.5, ..f }
                .check()
                .unwrap_err()
                .contains("drop")
        );
    }
}
