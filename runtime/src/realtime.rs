//! The pieces of a loop on the real clock (issue 25, `tagan run`): the
//! monotonic clock and absolute-deadline sleeping ([`clock`]), the request
//! for real-time scheduling and what the system said ([`clock::go_realtime`]),
//! and the loop's own measurements without allocation ([`stats`]).

pub mod clock;
pub mod serve;
pub mod stats;
