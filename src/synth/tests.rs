//! Synthesis refuses what the renderer cannot draw, before writing anything.

use super::*;

fn rig() -> Rig {
    let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/rigs/chiba-mvhand"));
    match Rig::load(path) {
        Ok(r) => r,
        Err(e) => panic!("the default rig is missing or broken: {e}"),
    }
}

#[test]
fn a_charuco_target_is_refused_not_drawn_as_a_checkerboard() {
    let mut rig = rig();
    let t = rig
        .targets
        .iter()
        .position(|t| t.mount == Mount::World)
        .expect("the default rig has a world target");
    rig.targets[t].board = BoardSpec::Charuco {
        squares_x: 8,
        squares_y: 6,
        square_m: 0.02,
        marker_m: 0.015,
        dictionary: "DICT_6X6_250".into(),
    };
    let name = rig.targets[t].name.clone();
    let dir = std::env::temp_dir().join(format!("tagan-synth-charuco-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let opts = SynthOptions {
        frames: 2,
        supersampling: 1,
        ..SynthOptions::default()
    };
    let err = synthesize(&rig, None, &dir, &opts).expect_err("a ChArUco target must be refused");
    let message = err.to_string();
    println!("{message}");
    assert!(
        matches!(&err, SynthError::UnsupportedTarget { target, kind } if *target == name && kind == "ChArUco"),
        "{err:?}"
    );
    assert!(message.contains("ChArUco") && message.contains(&name));
    assert!(!dir.exists(), "nothing may be written for a refused target");
    // The checkerboard it would have been drawn as is refused too, directly.
    assert!(checkerboard_of(&rig.targets[t]).is_err());
    let other = rig.targets.iter().find(|t| t.mount == Mount::Tool);
    if let Some(checker) = other {
        assert!(checkerboard_of(checker).is_ok());
    }
}
