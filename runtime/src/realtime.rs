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
