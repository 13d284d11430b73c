//! Live cameras (issue 28): which views of a board held in front of a
//! camera to keep ([`keep`]: stillness and coverage, always built), and,
//! behind the cargo feature `live` (GStreamer's system libraries), the
//! cameras' streams ([`source`]) and the capture session that keeps views
//! into a folder `tagan captures import --images` reads ([`session`]).

pub mod keep;
#[cfg(feature = "live")]
pub mod session;
#[cfg(feature = "live")]
pub mod source;
