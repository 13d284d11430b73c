//! The pieces of a loop on the real clock (issue 25, `tagan run`): the
//! monotonic clock and absolute-deadline sleeping ([`clock`]), the request
//! for real-time scheduling and what the system said ([`clock::go_realtime`]),
//! the loop's own measurements without allocation ([`stats`]), the loop
//! itself ([`serve`]) and the network's faults made on purpose for its
//! tests ([`faults`]).

pub mod clock;
pub mod faults;
pub mod serve;
pub mod stats;

use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr};

/// The local address (any port) to send to `peer` from: loopback for a
/// peer on loopback (every test, one host), the unspecified address (any
/// interface) for a peer on another host (the three-host set-up).
pub fn local_for(peer: SocketAddr) -> SocketAddr {
    let ip = match (peer.ip().is_loopback(), peer.is_ipv6()) {
        (true, false) => IpAddr::V4(Ipv4Addr::LOCALHOST),
        (true, true) => IpAddr::V6(Ipv6Addr::LOCALHOST),
        (false, false) => IpAddr::V4(Ipv4Addr::UNSPECIFIED),
        (false, true) => IpAddr::V6(Ipv6Addr::UNSPECIFIED),
    };
    SocketAddr::new(ip, 0)
}

#[cfg(test)]
mod tests {
    /// A peer on loopback is reached from loopback (tests never leave it).
    #[test]
    fn a_loopback_peer_is_sent_to_from_loopback() {
        for peer in ["127.0.0.1:47000", "[::1]:47000"] {
            let local = super::local_for(peer.parse().unwrap());
            assert!(local.ip().is_loopback() && local.port() == 0, "{local}");
        }
    }
}
