//! Test bags' message bodies.

/// A little-endian CDR encoder (ROS 2's `cdr` message encoding), written
/// apart from the importer's reader.
pub struct Cdr(pub Vec<u8>);

impl Cdr {
    pub fn new() -> Self {
        Cdr(vec![0, 1, 0, 0])
    }
    pub fn align(&mut self, n: usize) {
        while !(self.0.len() - 4).is_multiple_of(n) {
            self.0.push(0);
        }
    }
    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.0.push(v);
        self
    }
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.align(4);
        self.0.extend(v.to_le_bytes());
        self
    }
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.align(8);
        self.0.extend(v.to_le_bytes());
        self
    }
    pub fn string(&mut self, s: &str) -> &mut Self {
        self.u32(s.len() as u32 + 1);
        self.0.extend(s.as_bytes());
        self.0.push(0);
        self
    }
    pub fn bytes(&mut self, b: &[u8]) -> &mut Self {
        self.u32(b.len() as u32);
        self.0.extend(b);
        self
    }
    /// `std_msgs/Header` with a stamp (0 = unstamped), rounded to the ns.
    pub fn header(&mut self, t: f64) -> &mut Self {
        let ns = (t * 1e9).round() as i64;
        self.stamp(
            ns.div_euclid(1_000_000_000) as i32 as u32,
            ns.rem_euclid(1_000_000_000) as u32,
        )
    }
    /// `std_msgs/Header` with `sec` and `nanosec` as they go on the wire.
    pub fn stamp(&mut self, sec: u32, nanosec: u32) -> &mut Self {
        self.u32(sec).u32(nanosec);
        self.string("frame")
    }
}
