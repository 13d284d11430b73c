use std::collections::BTreeMap;
use std::io::Write;
use std::process::Command as Process;

use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use zerocopy::FromZeros;

use super::*;

/// The wire contract: its tables are checked against the layout below.
const DOC: &str = include_str!("../../../../docs/reference/wire.md");

fn joints7() -> Joints {
    let q: Vec<f64> = (0..7).map(|i| 0.1 * (i + 1) as f64).collect();
    let qd: Vec<f64> = (0..7).map(|i| 0.25 * i as f64 - 1.0).collect();
    Joints::from_slices(&q, &qd).unwrap()
}

/// One message of every kind, with awkward values (extremes, a NaN, an
/// infinity, a negative zero, a multi-byte text).
fn samples() -> Vec<Message> {
    let j = joints7();
    vec![
        Message::Centroid(Centroid::new(
            7,
            42,
            CameraId::Hand(3),
            1_715_000_000.123_456,
            [161.25, 97.5],
            42.0,
            Centroid::FOUND | Centroid::AT_BORDER,
        )),
        Message::Centroid(Centroid::new(
            u32::MAX,
            u64::MAX,
            CameraId::StereoRight,
            f64::NAN,
            [f64::INFINITY, -0.0],
            f64::MIN_POSITIVE,
            0,
        )),
        Message::Centroid(Centroid::new(
            1,
            0,
            CameraId::StereoLeft,
            0.0,
            [0.0, 0.0],
            0.0,
            u32::MAX,
        )),
        Message::JointState(JointState::new(10, 1 << 40, 1_715_000_000.001, &j)),
        Message::JointState(
            JointState::new(10, 2, 1_715_000_000.002, &j).with_flags(JointState::HOMING),
        ),
        Message::JointState(JointState::new(10, 0, -1.0, &Joints::default())),
        Message::JointState(JointState::new(
            10,
            3,
            2.0,
            &Joints::from_slices(&[1.0; MAX_DOF], &[-1.0; MAX_DOF]).unwrap(),
        )),
        Message::Command(
            Command::new(
                100,
                123_456_789,
                1_715_000_000.002,
                &j,
                Phase::Catching,
                17,
                Command::CORRECTED | Command::PLAN_REFUSED,
            )
            .with_catch_time(1_715_000_000.35),
        ),
        Message::Command(Command::new(100, 0, 0.5, &j, Phase::Waiting, 0, 0)),
        Message::Command(Command::new(100, 1, 0.5, &j, Phase::Tracking, u32::MAX, 2)),
        Message::Status(Status::new(
            100,
            9,
            1_715_000_000.5,
            Status::DEGRADED,
            [1000, 3, 2, 5, 0, 11, 1, 4, 0, 9],
            "degraded: no joint state for 12 ms (\u{e9})",
        )),
        Message::Status(Status::new(
            100,
            10,
            3.0,
            Status::RUNNING,
            [u32::MAX; STATUS_COUNTERS],
            &"x".repeat(STATUS_TEXT),
        )),
        Message::Status(Status::new(100, 11, 4.0, Status::FAULT, [0; 10], "")),
    ]
}

#[test]
fn every_kind_round_trips_and_has_its_documented_size() {
    let mut kinds = Vec::new();
    for m in samples() {
        let bytes = m.as_bytes();
        assert_eq!(bytes.len(), m.kind().size());
        let back = parse(bytes).unwrap_or_else(|e| panic!("{m:?}: {e}"));
        // Bitwise: the NaN comes back as the same NaN.
        assert_eq!(back, m);
        assert_eq!(back.as_bytes(), bytes);
        assert_eq!(back.header().magic, MAGIC);
        assert_eq!(back.header().version.get(), VERSION);
        assert_eq!(back.header().kind.get(), m.kind().code());
        kinds.push(m.kind());
    }
    for k in [
        Kind::Centroid,
        Kind::JointState,
        Kind::Command,
        Kind::Status,
    ] {
        assert!(kinds.contains(&k), "{k:?} has no sample");
        assert_eq!(Kind::from_code(k.code()), Some(k));
    }
    assert_eq!(size_of::<Header>(), 24);
    assert_eq!(Kind::Centroid.size(), 72);
    assert_eq!(Kind::JointState.size(), 168);
    assert_eq!(Kind::Command.size(), 184);
    assert_eq!(Kind::Status.size(), 144);
    // Alignment 1: a datagram can be read in place from any buffer offset.
    assert_eq!(align_of::<Centroid>(), 1);
    assert_eq!(align_of::<JointState>(), 1);
    assert_eq!(align_of::<Command>(), 1);
    assert_eq!(align_of::<Status>(), 1);
}

#[test]
fn the_accessors_give_back_what_was_encoded() {
    let j = joints7();
    let Ok(Message::Centroid(c)) = parse(
        Centroid::new(
            7,
            42,
            CameraId::Hand(3),
            12.5,
            [161.25, 97.5],
            42.0,
            Centroid::FOUND,
        )
        .as_bytes(),
    ) else {
        panic!("not a centroid")
    };
    assert_eq!(
        (c.header.sender(), c.header.seq(), c.camera()),
        (7, 42, Some(CameraId::Hand(3)))
    );
    assert_eq!(
        (c.t_img(), c.uv(), c.area.get()),
        (12.5, [161.25, 97.5], 42.0)
    );
    assert!(c.found());
    for (cam, source, index) in [
        (CameraId::StereoLeft, 0, 0),
        (CameraId::StereoRight, 0, 1),
        (CameraId::Hand(0), 1, 0),
        (CameraId::Hand(u32::MAX), 1, u32::MAX),
    ] {
        let c = Centroid::new(1, 0, cam, 0.0, [0.0; 2], 0.0, 0);
        assert_eq!((c.source.get(), c.camera.get()), (source, index));
        assert_eq!(c.camera(), Some(cam));
        assert!(!c.found());
    }
    // A stereo index other than 0 or 1, or an unknown source, is no camera.
    let mut c = Centroid::new(1, 0, CameraId::StereoLeft, 0.0, [0.0; 2], 0.0, 0);
    c.camera = U32::new(2);
    assert_eq!(c.camera(), None);
    c.source = U32::new(2);
    c.camera = U32::new(0);
    assert_eq!(c.camera(), None);

    let s = JointState::new(10, 5, 1.5, &j);
    assert_eq!((s.t(), s.joints()), (1.5, j));
    assert_eq!(s.joints().q[7], 0.0);
    assert_eq!(s.joints().qd[7], 0.0);
    assert!(!s.homing() && s.with_flags(JointState::HOMING).homing());

    for phase in [Phase::Waiting, Phase::Tracking, Phase::Catching] {
        let c = Command::new(100, 1, 2.5, &j, phase, 3, Command::REJECTED);
        assert_eq!(c.phase(), Some(phase));
        assert_eq!((c.t(), c.joints(), c.plan_id.get()), (2.5, j, 3));
        assert_eq!(c.flags.get(), Command::REJECTED);
    }
    let mut c = Command::new(100, 1, 2.5, &j, Phase::Waiting, 0, 0);
    // The catch time is read only while catching.
    assert_eq!(c.with_catch_time(3.0).catch_time(), None);
    let catching = Command::new(100, 1, 2.5, &j, Phase::Catching, 3, 0);
    assert_eq!(catching.catch_time(), None);
    assert_eq!(catching.with_catch_time(3.0).catch_time(), Some(3.0));
    c.phase = U32::new(3);
    assert_eq!(c.phase(), None);

    assert_eq!(
        Joints::from_slices(&[1.0, 2.0], &[3.0, 4.0]).map(|j| (j.dof, j.q[..3].to_vec())),
        Some((2, vec![1.0, 2.0, 0.0]))
    );
    assert_eq!(Joints::from_slices(&[1.0], &[]), None);
    assert_eq!(Joints::from_slices(&[0.0; 9], &[0.0; 9]), None);
}

#[test]
fn the_status_text_is_cut_at_a_character_boundary_and_read_up_to_the_nul() {
    let s = Status::new(1, 0, 0.0, Status::RUNNING, [0; 10], "hello");
    assert_eq!(s.text(), "hello");
    assert!(s.text[5..].iter().all(|&b| b == 0));
    let full = "y".repeat(STATUS_TEXT);
    assert_eq!(Status::new(1, 0, 0.0, 0, [0; 10], &full).text(), full);
    // 63 ASCII bytes then a two-byte character: the character is dropped.
    let long = format!("{}\u{e9}", "a".repeat(63));
    let s = Status::new(1, 0, 0.0, 0, [0; 10], &long);
    assert_eq!(s.text(), "a".repeat(63));
    let long = format!("{}\u{e9}", "a".repeat(62));
    assert_eq!(Status::new(1, 0, 0.0, 0, [0; 10], &long).text(), long);
    assert_eq!(
        Status::new(1, 0, 0.0, 0, [0; 10], &"\u{1f3be}".repeat(20)).text(),
        "\u{1f3be}".repeat(16)
    );
    // A hostile text: read up to the first byte that is not UTF-8.
    let mut s = Status::new(1, 0, 0.0, 0, [7; 10], "ok");
    s.text = [0xff; STATUS_TEXT];
    s.text[..3].copy_from_slice(b"abc");
    assert_eq!(s.text(), "abc");
    s.text[0] = 0x80;
    assert_eq!(s.text(), "");
    assert_eq!(s.counters(), [7; 10]);
}

/// What `parse` must answer, by hand from `docs/reference/wire.md` (not from the
/// structs): `Ok(kind code)` or the error.
fn reference(b: &[u8]) -> Result<u16, WireError> {
    if b.len() < 24 {
        return Err(WireError::TooShort { got: b.len() });
    }
    let magic = [b[0], b[1], b[2], b[3]];
    if &magic != b"TGWR" {
        return Err(WireError::BadMagic { got: magic });
    }
    let version = u16::from_le_bytes([b[4], b[5]]);
    if version != 2 {
        return Err(WireError::BadVersion { got: version });
    }
    let code = u16::from_le_bytes([b[6], b[7]]);
    let (kind, want) = match code {
        1 => (Kind::Centroid, 72),
        2 => (Kind::JointState, 168),
        3 => (Kind::Command, 184),
        4 => (Kind::Status, 144),
        _ => return Err(WireError::UnknownKind { got: code }),
    };
    if b.len() != want {
        return Err(WireError::WrongSize {
            kind,
            got: b.len(),
            want,
        });
    }
    Ok(code)
}

#[test]
fn every_prefix_and_every_extension_of_every_message_is_refused() {
    for m in samples() {
        let bytes = m.as_bytes();
        let kind = m.kind();
        for len in 0..bytes.len() {
            let want = if len < HEADER_SIZE {
                WireError::TooShort { got: len }
            } else {
                WireError::WrongSize {
                    kind,
                    got: len,
                    want: kind.size(),
                }
            };
            assert_eq!(parse(&bytes[..len]), Err(want), "{kind:?}, {len} bytes");
        }
        for extra in 1..=64 {
            let mut longer = bytes.to_vec();
            longer.extend(std::iter::repeat_n(0u8, extra));
            assert_eq!(
                parse(&longer),
                Err(WireError::WrongSize {
                    kind,
                    got: bytes.len() + extra,
                    want: kind.size(),
                }),
                "{kind:?} + {extra} bytes"
            );
        }
    }
}

#[test]
fn wrong_magic_version_kind_or_size_gives_its_error() {
    for m in samples() {
        let good = m.as_bytes().to_vec();
        let kind = m.kind();
        for i in 0..4 {
            for x in [0u8, 0x20, 0x74, 0xff, good[i] ^ 1] {
                if x == good[i] {
                    continue;
                }
                let mut b = good.clone();
                b[i] = x;
                let mut got = MAGIC;
                got[i] = x;
                assert_eq!(parse(&b), Err(WireError::BadMagic { got }));
            }
        }
        // 0x0200 is version 2 written big-endian; 1 the old version.
        for v in [0u16, 1, 3, 0x0200, 0xffff] {
            let mut b = good.clone();
            b[4..6].copy_from_slice(&v.to_le_bytes());
            assert_eq!(parse(&b), Err(WireError::BadVersion { got: v }));
            // The first failing check wins.
            b[0] = b'X';
            assert!(matches!(parse(&b), Err(WireError::BadMagic { .. })));
        }
        for k in [0u16, 5, 6, 0x0100, 0x0200, 0xffff] {
            let mut b = good.clone();
            b[6..8].copy_from_slice(&k.to_le_bytes());
            assert_eq!(parse(&b), Err(WireError::UnknownKind { got: k }));
        }
        // The header of this kind on a datagram of another kind's size.
        for other in [
            Kind::Centroid,
            Kind::JointState,
            Kind::Command,
            Kind::Status,
        ] {
            let mut b = good.clone();
            b.resize(other.size(), 0xa5);
            let want = if other == kind {
                Ok(kind)
            } else {
                Err(WireError::WrongSize {
                    kind,
                    got: other.size(),
                    want: kind.size(),
                })
            };
            assert_eq!(parse(&b).map(|m| m.kind()), want);
        }
        let mut b = good[..HEADER_SIZE].to_vec();
        assert_eq!(
            parse(&b),
            Err(WireError::WrongSize {
                kind,
                got: HEADER_SIZE,
                want: kind.size(),
            })
        );
        b[0] = 0;
        b.truncate(HEADER_SIZE - 1);
        assert_eq!(
            parse(&b),
            Err(WireError::TooShort {
                got: HEADER_SIZE - 1
            })
        );
    }
    assert_eq!(parse(&[]), Err(WireError::TooShort { got: 0 }));
    // The errors say what is wrong.
    let e = WireError::WrongSize {
        kind: Kind::Command,
        got: 175,
        want: 184,
    };
    assert_eq!(
        e.to_string(),
        "a Command datagram of 175 bytes (a Command is 184 bytes)"
    );
    assert_eq!(
        WireError::TooShort { got: 3 }.to_string(),
        "a datagram of 3 bytes is shorter than the 24-byte header"
    );
    assert_eq!(
        WireError::BadVersion { got: 256 }.to_string(),
        "wire version 256 (this receiver reads version 2)"
    );
}

#[test]
fn random_buffers_never_panic_and_get_the_reference_answer() {
    let mut rng = ChaCha8Rng::seed_from_u64(25);
    let mut seen: BTreeMap<&str, u32> = BTreeMap::new();
    let mut buf = [0u8; 300];
    for n in 0..100_000 {
        // Four shapes, from pure noise to a valid header of a valid size,
        // so every check is reached.
        let shape = n % 4;
        let drawn = Kind::from_code(rng.random_range(1..=4)).unwrap();
        let len = if shape < 3 {
            rng.random_range(0..=300usize)
        } else if rng.random_bool(0.5) {
            drawn.size()
        } else {
            drawn
                .size()
                .saturating_add_signed(rng.random_range(-3..=3i32) as isize)
        };
        let b = &mut buf[..len];
        rng.fill_bytes(b);
        if shape >= 1 && len >= 4 {
            b[..4].copy_from_slice(&MAGIC);
        }
        if shape >= 2 && len >= 8 {
            if shape == 2 || rng.random_bool(0.9) {
                b[4..6].copy_from_slice(&VERSION.to_le_bytes());
            }
            let code: u16 = if shape == 3 {
                drawn.code()
            } else {
                rng.random_range(0..=6)
            };
            b[6..8].copy_from_slice(&code.to_le_bytes());
        }
        let got = parse(b);
        assert_eq!(
            got.as_ref().map(|m| m.kind().code()).map_err(|e| *e),
            reference(b),
            "buffer {n}: {b:02x?}"
        );
        let name = match &got {
            Ok(m) => {
                assert_eq!(m.as_bytes(), &b[..]);
                match m.kind() {
                    Kind::Centroid => "centroid",
                    Kind::JointState => "joint state",
                    Kind::Command => "command",
                    Kind::Status => "status",
                }
            }
            Err(WireError::TooShort { .. }) => "too short",
            Err(WireError::BadMagic { .. }) => "bad magic",
            Err(WireError::BadVersion { .. }) => "bad version",
            Err(WireError::UnknownKind { .. }) => "unknown kind",
            Err(WireError::WrongSize { .. }) => "wrong size",
        };
        *seen.entry(name).or_default() += 1;
    }
    for name in [
        "centroid",
        "joint state",
        "command",
        "status",
        "too short",
        "bad magic",
        "bad version",
        "unknown kind",
        "wrong size",
    ] {
        assert!(
            seen.get(name).is_some_and(|&c| c >= 100),
            "{name}: {seen:?}"
        );
    }
}

/// One `##` section of `docs/reference/wire.md` that describes a layout.
#[derive(Debug, Default)]
struct Section {
    /// Total size from the heading (`## Centroid — kind 1, 72 bytes`).
    size: usize,
    /// The kind code from the heading (0 for the header).
    kind: u16,
    /// The Python `struct` format given for it.
    format: String,
    /// The layout table: offset, size, type, field.
    rows: Vec<(usize, usize, String, String)>,
}

/// The constant tables of the document (`#### Centroid flags`: (bit or
/// value, name)).
type Constants = BTreeMap<String, Vec<(u32, String)>>;

/// The document's layout sections by name, and its constant tables.
fn read_doc() -> (BTreeMap<String, Section>, Constants) {
    #[derive(PartialEq)]
    enum Table {
        None,
        Layout,
        Constants,
    }
    let mut sections: BTreeMap<String, Section> = BTreeMap::new();
    let mut constants = Constants::new();
    let mut section: Option<String> = None;
    let mut constant: Option<String> = None;
    let mut table = Table::None;
    let mut layouts_seen = 0;
    for line in DOC.lines() {
        if let Some(h) = line.strip_prefix("## ") {
            section = None;
            constant = None;
            if let Some((name, rest)) = h.split_once(" — ") {
                let size = rest
                    .strip_suffix(" bytes")
                    .and_then(|r| r.rsplit(' ').next())
                    .and_then(|s| s.parse().ok())
                    .unwrap_or_else(|| panic!("no size in {line:?}"));
                let kind = rest
                    .strip_prefix("kind ")
                    .and_then(|r| r.split(',').next())
                    .map_or(0, |k| k.parse().unwrap());
                let prev = sections.insert(
                    name.to_string(),
                    Section {
                        size,
                        kind,
                        ..Section::default()
                    },
                );
                assert!(prev.is_none(), "two sections {name}");
                section = Some(name.to_string());
            }
            continue;
        }
        if let Some(h) = line.strip_prefix("#### ") {
            constant = Some(h.to_string());
            continue;
        }
        if let (Some(f), Some(s)) = (line.strip_prefix("Python `struct` format: `"), &section) {
            sections.get_mut(s).unwrap().format = f.trim_end_matches('`').to_string();
            continue;
        }
        if !line.starts_with('|') {
            table = Table::None;
            continue;
        }
        if line.starts_with("|---") {
            continue;
        }
        let cells: Vec<&str> = line
            .trim_matches('|')
            .split('|')
            .map(|c| c.trim())
            .collect();
        if table == Table::None {
            table = match cells[0] {
                "Offset" => Table::Layout,
                "Bit" | "Value" | "Index" if constant.is_some() => Table::Constants,
                _ => Table::None,
            };
            if table == Table::Layout {
                let s = section.as_ref().expect("a layout table outside a section");
                assert!(
                    sections[s].rows.is_empty(),
                    "two layout tables in {s} (or one under a #### heading)"
                );
                assert!(constant.is_none(), "a layout table under #### {constant:?}");
                assert_eq!(
                    cells,
                    ["Offset", "Size", "Type", "Field", "Meaning", "Units"]
                );
                layouts_seen += 1;
            }
            continue;
        }
        match table {
            Table::Layout => {
                assert_eq!(cells.len(), 6, "{line}");
                let s = sections.get_mut(section.as_ref().unwrap()).unwrap();
                s.rows.push((
                    cells[0]
                        .parse()
                        .unwrap_or_else(|_| panic!("offset in {line}")),
                    cells[1]
                        .parse()
                        .unwrap_or_else(|_| panic!("size in {line}")),
                    cells[2].to_string(),
                    cells[3].to_string(),
                ));
            }
            Table::Constants => {
                let c = constants.entry(constant.clone().unwrap()).or_default();
                c.push((
                    cells[0]
                        .parse()
                        .unwrap_or_else(|_| panic!("value in {line}")),
                    cells[1].to_string(),
                ));
            }
            Table::None => {}
        }
    }
    assert_eq!(layouts_seen, 5);
    (sections, constants)
}

/// `(field, offset, size)` of each field, in declaration order.
type Fields = Vec<(String, usize, usize)>;

/// `(field, offset, size)` of every field of `$t`, in declaration order.
macro_rules! layout {
    ($t:ty { $($f:ident),* $(,)? }) => {{
        let z = <$t>::new_zeroed();
        vec![$((
            stringify!($f).to_string(),
            core::mem::offset_of!($t, $f),
            core::mem::size_of_val(&z.$f),
        )),*]
    }};
}

/// The size of a documented type: `u32`, `f64[8]`, `u8[64]`, `Header`.
fn type_size(ty: &str) -> usize {
    let (base, n) = match ty.split_once('[') {
        Some((b, n)) => (b, n.trim_end_matches(']').parse::<usize>().unwrap()),
        None => (ty, 1),
    };
    n * match base {
        "u8" => 1,
        "u16" => 2,
        "u32" => 4,
        "u64" | "f64" => 8,
        "Header" => HEADER_SIZE,
        _ => panic!("undocumented type {ty}"),
    }
}

#[test]
fn the_document_gives_every_field_at_its_real_offset_and_size() {
    let (sections, _) = read_doc();
    let real: Vec<(&str, u16, usize, Fields)> = vec![
        (
            "Header",
            0,
            size_of::<Header>(),
            layout!(Header {
                magic,
                version,
                kind,
                sender,
                reserved,
                seq
            }),
        ),
        (
            "Centroid",
            1,
            size_of::<Centroid>(),
            layout!(Centroid {
                header,
                source,
                camera,
                t_img,
                u,
                v,
                area,
                flags,
                reserved
            }),
        ),
        (
            "JointState",
            2,
            size_of::<JointState>(),
            layout!(JointState {
                header,
                t,
                dof,
                flags,
                q,
                qd
            }),
        ),
        (
            "Command",
            3,
            size_of::<Command>(),
            layout!(Command {
                header,
                t,
                dof,
                phase,
                q_cmd,
                qd_cmd,
                plan_id,
                flags,
                t_catch
            }),
        ),
        (
            "Status",
            4,
            size_of::<Status>(),
            layout!(Status {
                header,
                t,
                state,
                reserved,
                counters,
                text
            }),
        ),
    ];
    assert_eq!(
        sections.keys().collect::<Vec<_>>(),
        ["Centroid", "Command", "Header", "JointState", "Status"]
    );
    for (name, kind, size, fields) in &real {
        let s = &sections[*name];
        assert_eq!((s.kind, s.size), (*kind, *size), "{name}: heading");
        if *kind != 0 {
            assert_eq!(Kind::from_code(*kind).map(Kind::size), Some(*size));
        }
        let doc: Vec<(String, usize, usize)> = s
            .rows
            .iter()
            .map(|(o, n, _, f)| (f.clone(), *o, *n))
            .collect();
        assert_eq!(&doc, fields, "{name}: the table against the struct");
        // The rows tile the datagram: no gap, no overlap, nothing past
        // the end, and each type has its row's size.
        let mut end = 0;
        for (offset, n, ty, field) in &s.rows {
            assert_eq!(
                *offset, end,
                "{name}.{field} does not follow its predecessor"
            );
            assert_eq!(type_size(ty), *n, "{name}.{field}: type {ty}");
            assert_eq!(offset % type_size(ty.split('[').next().unwrap()).min(8), 0);
            end += n;
        }
        assert_eq!(end, *size, "{name}: the rows do not cover the datagram");
        // The Python format of the section is the one the test script uses.
        assert!(
            PYTHON.contains(&format!("'{}'", s.format)),
            "{name}: format {:?} is not the script's",
            s.format
        );
    }
    // The sizes the introduction lists.
    assert!(DOC.contains(
        "header 24 bytes; `Centroid` 72, `JointState` 168, `Command` 184,\n  `Status` 144"
    ));
}

#[test]
fn the_documents_codes_flags_and_counters_are_the_constants() {
    let (_, constants) = read_doc();
    let bits = |v: &[(&str, u32)]| -> Vec<(u32, String)> {
        v.iter()
            .map(|(n, mask)| {
                assert_eq!(mask.count_ones(), 1, "{n}");
                (mask.trailing_zeros(), n.to_string())
            })
            .collect()
    };
    let values = |v: &[(&str, u32)]| -> Vec<(u32, String)> {
        v.iter().map(|(n, x)| (*x, n.to_string())).collect()
    };
    let want: Constants = [
        (
            "Centroid flags",
            bits(&[
                ("FOUND", Centroid::FOUND),
                ("AT_BORDER", Centroid::AT_BORDER),
                ("MULTIPLE", Centroid::MULTIPLE),
            ]),
        ),
        ("JointState flags", bits(&[("HOMING", JointState::HOMING)])),
        (
            "Command phase",
            values(&[
                ("WAITING", Command::phase_code(Phase::Waiting)),
                ("TRACKING", Command::phase_code(Phase::Tracking)),
                ("CATCHING", Command::phase_code(Phase::Catching)),
            ]),
        ),
        (
            "Command flags",
            bits(&[
                ("CORRECTED", Command::CORRECTED),
                ("REJECTED", Command::REJECTED),
                ("PLAN_REFUSED", Command::PLAN_REFUSED),
            ]),
        ),
        (
            "Status state",
            values(&[
                ("RUNNING", Status::RUNNING),
                ("STARTING", Status::STARTING),
                ("DEGRADED", Status::DEGRADED),
                ("FAULT", Status::FAULT),
            ]),
        ),
        (
            "Status counters",
            [
                ("ACCEPTED", Status::ACCEPTED),
                ("MALFORMED", Status::MALFORMED),
                ("OUT_OF_ORDER", Status::OUT_OF_ORDER),
                ("LOST", Status::LOST),
                ("NON_FINITE", Status::NON_FINITE),
                ("STALE", Status::STALE),
                ("UNKNOWN_CAMERA", Status::UNKNOWN_CAMERA),
                ("GEOMETRY", Status::GEOMETRY),
                ("INCONSISTENT", Status::INCONSISTENT),
                ("OVERRUNS", Status::OVERRUNS),
            ]
            .iter()
            .map(|(n, i)| (*i as u32, n.to_string()))
            .collect(),
        ),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    assert_eq!(constants, want);
    assert_eq!(want["Status counters"].len(), STATUS_COUNTERS);
    // The stereo/hand source codes are in the Centroid table's text.
    assert!(DOC.contains("0 the external stereo pair, 1 the hand cameras"));
    assert_eq!((Centroid::STEREO, Centroid::HAND), (0, 1));
}

/// The Python sender of the cross-language test, written from the tables
/// of `docs/reference/wire.md` with nothing but the standard `struct` module.
const PYTHON: &str = r#"
import os
import struct
import sys

out = sys.argv[1]

HEADER = '<4sHHIIQ'
CENTROID = '<4sHHIIQIIddddII'
JOINT_STATE = '<4sHHIIQdII8d8d'
COMMAND = '<4sHHIIQdII8d8dIId'
STATUS = '<4sHHIIQdII10I64s'
for fmt, size in ((HEADER, 24), (CENTROID, 72), (JOINT_STATE, 168),
                  (COMMAND, 184), (STATUS, 144)):
    assert struct.calcsize(fmt) == size, (fmt, struct.calcsize(fmt), size)


def write(name, data):
    with open(os.path.join(out, name), 'wb') as f:
        f.write(data)


# magic, version, kind, sender, reserved, seq
def header(kind, sender, seq):
    return (b'TGWR', 2, kind, sender, 0, seq)


# Hand camera 3 (source 1), found and at the border (bits 0 and 1).
write('centroid_hand.bin', struct.pack(
    CENTROID, *header(1, 7, 42), 1, 3, 1715000000.123456,
    161.25, 97.5, 42.0, 1 | 2, 0))
# The stereo pair's right camera (source 0, camera 1), no ball.
write('centroid_right.bin', struct.pack(
    CENTROID, *header(1, 2, 0), 0, 1, 12.5, 0.0, 0.0, 0.0, 0, 0))

q = [0.1 * (i + 1) for i in range(7)] + [0.0]
qd = [0.25 * i - 1.0 for i in range(7)] + [0.0]
write('joint_state.bin', struct.pack(
    JOINT_STATE, *header(2, 10, 2**40 + 5), 1715000000.001, 7, 1, *q, *qd))

# Phase 2 (catching), plan 17, flags CORRECTED | PLAN_REFUSED.
write('command.bin', struct.pack(
    COMMAND, *header(3, 100, 123456789), 1715000000.002, 7, 2,
    *q, *qd, 17, 1 | 4, 1715000000.35))

counters = [1000, 3, 2, 5, 0, 11, 1, 4, 0, 9]
text = 'degraded: no joint state for 12 ms (\u00e9)'.encode('utf-8')
write('status.bin', struct.pack(
    STATUS, *header(4, 100, 2**64 - 1), 1715000000.5, 2, 0, *counters, text))
"#;

/// Whether `python3` runs; a plain skip line if not, a failure under
/// `TAGAN_REQUIRE_TOOLS=1`.
fn python3() -> bool {
    let found = Process::new("python3")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !found {
        let required = std::env::var("TAGAN_REQUIRE_TOOLS").is_ok_and(|v| v == "1");
        assert!(
            !required,
            "python3 is not installed and TAGAN_REQUIRE_TOOLS=1"
        );
        // Past the harness's capture: a skip nobody sees is a silent skip.
        let _ = writeln!(std::io::stderr(), "skipped: python3 is not installed");
    }
    found
}

#[test]
fn datagrams_written_by_python_struct_parse() {
    if !python3() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("tagan-wire-python-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let script = dir.join("send.py");
    std::fs::write(&script, PYTHON).unwrap();
    let out = Process::new("python3")
        .arg(&script)
        .arg(&dir)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "send.py failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let read = |name: &str| -> Vec<u8> {
        std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
    };

    let bytes = read("centroid_hand.bin");
    let Ok(Message::Centroid(c)) = parse(&bytes) else {
        panic!("centroid_hand.bin: {:?}", parse(&bytes))
    };
    assert_eq!((c.header.sender(), c.header.seq()), (7, 42));
    assert_eq!(c.camera(), Some(CameraId::Hand(3)));
    assert_eq!(c.t_img(), 1_715_000_000.123_456);
    assert_eq!((c.uv(), c.area.get()), ([161.25, 97.5], 42.0));
    assert_eq!(c.flags.get(), Centroid::FOUND | Centroid::AT_BORDER);
    assert!(c.found());
    // Byte for byte what the Rust sender writes.
    let rust = Centroid::new(
        7,
        42,
        CameraId::Hand(3),
        1_715_000_000.123_456,
        [161.25, 97.5],
        42.0,
        Centroid::FOUND | Centroid::AT_BORDER,
    );
    assert_eq!(rust.as_bytes(), &bytes[..]);

    let bytes = read("centroid_right.bin");
    let Ok(Message::Centroid(c)) = parse(&bytes) else {
        panic!("centroid_right.bin: {:?}", parse(&bytes))
    };
    assert_eq!(c.camera(), Some(CameraId::StereoRight));
    assert_eq!((c.header.sender(), c.header.seq(), c.t_img()), (2, 0, 12.5));
    assert!(!c.found());
    assert_eq!(
        Centroid::new(2, 0, CameraId::StereoRight, 12.5, [0.0; 2], 0.0, 0).as_bytes(),
        &bytes[..]
    );

    let j = joints7();
    let bytes = read("joint_state.bin");
    let Ok(Message::JointState(s)) = parse(&bytes) else {
        panic!("joint_state.bin: {:?}", parse(&bytes))
    };
    assert_eq!((s.header.sender(), s.header.seq()), (10, (1 << 40) + 5));
    assert_eq!((s.t(), s.joints()), (1_715_000_000.001, j));
    assert_eq!(s.joints().q[6], 0.1 * 7.0);
    assert_eq!(s.joints().qd[0], -1.0);
    assert!(s.homing());
    assert_eq!(
        JointState::new(10, (1 << 40) + 5, 1_715_000_000.001, &j)
            .with_flags(JointState::HOMING)
            .as_bytes(),
        &bytes[..]
    );

    let bytes = read("command.bin");
    let Ok(Message::Command(c)) = parse(&bytes) else {
        panic!("command.bin: {:?}", parse(&bytes))
    };
    assert_eq!((c.header.sender(), c.header.seq()), (100, 123_456_789));
    assert_eq!((c.t(), c.joints()), (1_715_000_000.002, j));
    assert_eq!(c.phase(), Some(Phase::Catching));
    assert_eq!(c.plan_id.get(), 17);
    assert_eq!(c.flags.get(), Command::CORRECTED | Command::PLAN_REFUSED);
    assert_eq!(c.catch_time(), Some(1_715_000_000.35));
    assert_eq!(
        Command::new(
            100,
            123_456_789,
            1_715_000_000.002,
            &j,
            Phase::Catching,
            17,
            Command::CORRECTED | Command::PLAN_REFUSED
        )
        .with_catch_time(1_715_000_000.35)
        .as_bytes(),
        &bytes[..]
    );

    let bytes = read("status.bin");
    let Ok(Message::Status(s)) = parse(&bytes) else {
        panic!("status.bin: {:?}", parse(&bytes))
    };
    assert_eq!((s.header.sender(), s.header.seq()), (100, u64::MAX));
    assert_eq!((s.t(), s.state.get()), (1_715_000_000.5, Status::DEGRADED));
    let counters = [1000, 3, 2, 5, 0, 11, 1, 4, 0, 9];
    assert_eq!(s.counters(), counters);
    assert_eq!(s.counters()[Status::ACCEPTED], 1000);
    assert_eq!(s.counters()[Status::OVERRUNS], 9);
    assert_eq!(s.text(), "degraded: no joint state for 12 ms (\u{e9})");
    assert_eq!(
        Status::new(
            100,
            u64::MAX,
            1_715_000_000.5,
            Status::DEGRADED,
            counters,
            "degraded: no joint state for 12 ms (\u{e9})"
        )
        .as_bytes(),
        &bytes[..]
    );
    let _ = std::fs::remove_dir_all(&dir);
}
