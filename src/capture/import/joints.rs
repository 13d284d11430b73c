//! Joint-state messages (a bag's `JointState` topics, a JSON dump) merged
//! into one [`JointTrajectory`] of the rig's arm joints, by joint name.
//!
//! Each rig joint gets its own time series from the messages that name it
//! (messages may carry subsets, e.g. the arm and a gripper published
//! apart); each series must go strictly forward in time. If every joint
//! comes with the same stamps the trajectory is those samples; otherwise it
//! is sampled at the union of the stamps, each joint interpolated in its own
//! series, and a stamp where some joint has no samples within the gap
//! limit on both sides is left out (counted in the notes). A message
//! whose positions do not match its names one to one is refused.

use std::collections::BTreeSet;

use super::ImportError;
use crate::capture::trajectory::JointTrajectory;

/// One joint-state message.
#[derive(Debug, Clone, PartialEq)]
pub struct JointMessage {
    /// Where it came from (topic or file).
    pub source: String,
    /// Its index among that source's messages.
    pub index: usize,
    /// Stamp, s.
    pub time_s: f64,
    /// Joint names.
    pub names: Vec<String>,
    /// Positions, one per name.
    pub positions: Vec<f64>,
}

/// One joint's samples: `(time_s, value)`.
type Series = Vec<(f64, f64)>;

/// The rig's joints (`wanted`, in order) from `messages` (in recording
/// order), and notes on what was ignored or left out.
pub fn merge(
    messages: &[JointMessage],
    wanted: &[String],
    max_gap_s: f64,
) -> Result<(JointTrajectory, Vec<String>), ImportError> {
    let sources = || {
        let s: BTreeSet<&str> = messages.iter().map(|m| m.source.as_str()).collect();
        s.into_iter().collect::<Vec<_>>().join(", ")
    };
    if messages.is_empty() {
        return Err(ImportError::NoJointStates {
            origin: "the recording".into(),
        });
    }
    // More (or fewer) positions than names: which value is which joint's
    // is not known, and a guess would feed wrong angles to a calibration.
    if let Some(m) = messages.iter().find(|m| m.positions.len() != m.names.len()) {
        return Err(ImportError::Message {
            origin: m.source.clone(),
            index: m.index,
            field: "position".into(),
            message: format!(
                "{} positions for {} names (one position per name)",
                m.positions.len(),
                m.names.len()
            ),
        });
    }
    let series: Vec<Series> = wanted
        .iter()
        .map(|j| series_of(messages, j))
        .collect::<Result<_, _>>()?;
    if let Some(k) = series.iter().position(Vec::is_empty) {
        let seen: BTreeSet<&str> = messages
            .iter()
            .flat_map(|m| m.names.iter().map(String::as_str))
            .collect();
        return Err(ImportError::MissingJoint {
            joint: wanted[k].clone(),
            origin: sources(),
            available: seen.into_iter().map(str::to_string).collect(),
        });
    }
    let mut notes = Vec::new();
    let extra: BTreeSet<&str> = messages
        .iter()
        .flat_map(|m| m.names.iter().map(String::as_str))
        .filter(|n| !wanted.iter().any(|w| w == n))
        .collect();
    if !extra.is_empty() {
        notes.push(format!(
            "joints not in the rig's arm, ignored: {}",
            extra.into_iter().collect::<Vec<_>>().join(", ")
        ));
    }
    let (times, rows) = combine(&series, max_gap_s, &mut notes);
    let traj =
        JointTrajectory::new(wanted.to_vec(), times, rows).map_err(|e| ImportError::Joints {
            origin: sources(),
            message: e.to_string(),
        })?;
    Ok((traj, notes))
}

/// The samples of `joint`, checked to go forward in time.
fn series_of(messages: &[JointMessage], joint: &str) -> Result<Series, ImportError> {
    let mut s: Series = Vec::new();
    let mut last: Option<&JointMessage> = None;
    for m in messages {
        let Some(i) = m.names.iter().position(|n| n == joint) else {
            continue;
        };
        let Some(&v) = m.positions.get(i) else {
            return Err(ImportError::Message {
                origin: m.source.clone(),
                index: m.index,
                field: "position".into(),
                message: format!(
                    "{} positions for {} names",
                    m.positions.len(),
                    m.names.len()
                ),
            });
        };
        if let Some(p) = last
            && m.time_s <= p.time_s
        {
            return Err(ImportError::JointsBackwards {
                origin: m.source.clone(),
                index: m.index,
                joint: joint.into(),
                time_s: m.time_s,
                previous_s: p.time_s,
            });
        }
        if !(v.is_finite() && m.time_s.is_finite()) {
            return Err(ImportError::Message {
                origin: m.source.clone(),
                index: m.index,
                field: format!("position[{i}] ({joint})"),
                message: format!("{v} at {} s is not finite", m.time_s),
            });
        }
        s.push((m.time_s, v));
        last = Some(m);
    }
    Ok(s)
}

/// One row per stamp: the shared stamps, or the union with each joint
/// interpolated (stamps some joint cannot be interpolated at left out).
fn combine(
    series: &[Series],
    max_gap_s: f64,
    notes: &mut Vec<String>,
) -> (Vec<f64>, Vec<Vec<f64>>) {
    let same = series
        .iter()
        .all(|s| s.len() == series[0].len() && s.iter().zip(&series[0]).all(|(a, b)| a.0 == b.0));
    if same {
        let times = series[0].iter().map(|p| p.0).collect();
        let rows = (0..series[0].len())
            .map(|k| series.iter().map(|s| s[k].1).collect())
            .collect();
        return (times, rows);
    }
    let mut stamps: Vec<f64> = series.iter().flatten().map(|p| p.0).collect();
    stamps.sort_by(f64::total_cmp);
    stamps.dedup();
    let (mut times, mut rows, mut left_out) = (Vec::new(), Vec::new(), 0);
    for t in stamps {
        let row: Option<Vec<f64>> = series.iter().map(|s| at(s, t, max_gap_s)).collect();
        match row {
            Some(r) => {
                times.push(t);
                rows.push(r);
            }
            None => left_out += 1,
        }
    }
    notes.push(format!(
        "the joints come in separate messages: merged at {} stamps, {left_out} left out (a joint without samples within the gap limit around them)",
        times.len()
    ));
    (times, rows)
}

/// `s` at `t`: its sample there, or interpolated between neighbours at
/// most `max_gap_s` apart.
fn at(s: &Series, t: f64, max_gap_s: f64) -> Option<f64> {
    let i = s.partition_point(|p| p.0 < t);
    if s.get(i).is_some_and(|p| p.0 == t) {
        return Some(s[i].1);
    }
    let (a, b) = (s.get(i.checked_sub(1)?)?, s.get(i)?);
    (b.0 - a.0 <= max_gap_s).then(|| a.1 + (t - a.0) / (b.0 - a.0) * (b.1 - a.1))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg(index: usize, t: f64, names: &[&str], pos: &[f64]) -> JointMessage {
        JointMessage {
            source: "/joint_states".into(),
            index,
            time_s: t,
            names: names.iter().map(|s| s.to_string()).collect(),
            positions: pos.to_vec(),
        }
    }

    #[test]
    fn merges_by_name_subsets_and_refuses_backwards_and_missing() {
        let want = vec!["a".to_string(), "b".to_string()];
        // Shuffled names plus an extra joint.
        let m = [
            msg(0, 0.0, &["g", "b", "a"], &[9.0, 1.0, 0.0]),
            msg(1, 0.01, &["b", "g", "a"], &[1.1, 9.0, 0.1]),
        ];
        let (t, notes) = merge(&m, &want, 0.05).unwrap();
        assert_eq!(t.positions()[1], vec![0.1, 1.1]);
        assert!(notes[0].contains('g'), "{notes:?}");
        // Subsets at interleaved stamps: interpolated at the union.
        let m = [
            msg(0, 0.0, &["a"], &[0.0]),
            msg(1, 0.005, &["b"], &[1.0]),
            msg(2, 0.01, &["a"], &[0.2]),
            msg(3, 0.015, &["b"], &[2.0]),
        ];
        let (t, _) = merge(&m, &want, 0.05).unwrap();
        assert_eq!(t.times_s(), &[0.005, 0.01]);
        assert!((t.positions()[0][0] - 0.1).abs() < 1e-12);
        assert!((t.positions()[1][1] - 1.5).abs() < 1e-12);
        let back = [
            msg(0, 0.0, &["a", "b"], &[0.0, 0.0]),
            msg(1, -0.01, &["a", "b"], &[0.0, 0.0]),
        ];
        let e = merge(&back, &want, 0.05).unwrap_err().to_string();
        assert!(
            e.contains("/joint_states") && e.contains("message 1"),
            "{e}"
        );
        let e = merge(&back[..1], &["c".to_string()], 0.05)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`c`") && e.contains("a, b"), "{e}");
    }
}
