//! Test bags: ROS 2 bags (MCAP) written from messages, and a still-then-move
//! arm to stamp their joint states with.

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::Path;

/// A bag message: `(log time s, topic, schema, data)`.
pub type Msg = (f64, String, &'static str, Vec<u8>);

/// Messages written as an MCAP bag in log-time order.
pub fn write_bag(path: &Path, mut msgs: Vec<Msg>) {
    msgs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut w = mcap::Writer::new(BufWriter::new(std::fs::File::create(path).unwrap())).unwrap();
    let mut channels: BTreeMap<String, u16> = BTreeMap::new();
    for (k, (t, topic, schema, data)) in msgs.iter().enumerate() {
        let id = *channels.entry(topic.clone()).or_insert_with(|| {
            let def = format!("# {schema} (definition abridged)\nstd_msgs/Header header\n");
            let s = w.add_schema(schema, "ros2msg", def.as_bytes()).unwrap();
            w.add_channel(s, topic, "cdr", &BTreeMap::new()).unwrap()
        });
        let ns = (t * 1e9).round() as u64;
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: k as u32,
            log_time: ns,
            publish_time: ns,
        };
        w.write_to_known_channel(&header, data).unwrap();
    }
    w.finish().unwrap();
}

/// A session's frames on a joint clock, one a second from t = 100 s: the
/// stamps and each frame's joints, for [`arm_at`].
pub fn frame_stamps(set: &tagan::capture::CaptureSet) -> (Vec<f64>, Vec<Vec<f64>>) {
    let stamps = (0..set.frames.len()).map(|k| 100.0 + k as f64).collect();
    let q = set
        .frames
        .iter()
        .map(|f| f.joints.clone().unwrap())
        .collect();
    (stamps, q)
}

/// The arm still at `q[k]` for 0.3 s either side of `t[k]`, a smooth move
/// between.
pub fn arm_at(t: f64, stamps: &[f64], q: &[Vec<f64>]) -> Vec<f64> {
    let k = stamps.partition_point(|s| *s <= t);
    if k == 0 {
        return q[0].clone();
    }
    if k == stamps.len() {
        return q[k - 1].clone();
    }
    let (t0, t1) = (stamps[k - 1] + 0.3, stamps[k] - 0.3);
    let a = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
    let s = 0.5 - 0.5 * (std::f64::consts::PI * a).cos();
    q[k - 1]
        .iter()
        .zip(&q[k])
        .map(|(x, y)| x + s * (y - x))
        .collect()
}
