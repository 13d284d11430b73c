//! The camera model API: validation, unprojection refusals, the
//! monotonicity check, field of view, records and parameter access.

use super::*;

// ------------------------------------------------------------------
// Bad input.
// ------------------------------------------------------------------

#[test]
fn new_rejects_bad_parameters() {
    let bc = LensModel::BrownConrady;
    let d5 = [0.0; 5];
    let e = CameraModel::new(bc, 640, 480, f64::NAN, 500.0, 320.0, 240.0, &d5).unwrap_err();
    assert!(
        matches!(e, CameraError::NonFinite { name: "fx", .. }),
        "{e}"
    );
    assert!(e.to_string().contains("fx"));
    let e = CameraModel::new(bc, 640, 480, 500.0, -5.0, 320.0, 240.0, &d5).unwrap_err();
    assert!(
        matches!(e, CameraError::NonPositiveFocal { name: "fy", .. }),
        "{e}"
    );
    assert!(e.to_string().contains("fy"));
    let mut bad = d5;
    bad[3] = f64::INFINITY;
    let e = CameraModel::new(bc, 640, 480, 500.0, 500.0, 320.0, 240.0, &bad).unwrap_err();
    assert!(e.to_string().contains("p2"), "{e}");
    let e = CameraModel::new(bc, 640, 480, 500.0, 500.0, 320.0, 240.0, &[0.0; 4]).unwrap_err();
    assert!(
        matches!(
            e,
            CameraError::WrongDistortionLength {
                expected: 5,
                got: 4,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("brown-conrady"), "{e}");
    let e = CameraModel::new(
        LensModel::KannalaBrandt,
        640,
        480,
        500.0,
        500.0,
        320.0,
        240.0,
        &d5,
    )
    .unwrap_err();
    assert!(e.to_string().contains("k1, k2, k3, k4"), "{e}");
    let e = CameraModel::new(bc, 0, 480, 500.0, 500.0, 320.0, 240.0, &d5).unwrap_err();
    assert!(matches!(e, CameraError::EmptyImage { .. }));
    let e = CameraModel::new(bc, 640, 480, 500.0, 500.0, f64::NAN, 240.0, &d5).unwrap_err();
    assert!(e.to_string().contains("cx"), "{e}");
}

#[test]
fn unproject_refuses_pixels_outside_the_valid_region() {
    for (cam, uv) in [
        (hand_cam(), Vector2::new(1e4, -3e4)),
        (hand_cam(), Vector2::new(319.5, 99.5)),
        (kb_cam(), Vector2::new(-0.5, -0.5)),
        (kb_cam(), Vector2::new(1e6, 1e6)),
        (kb_wide(), Vector2::new(5e3, 0.0)),
    ] {
        let e = cam.unproject(&uv).unwrap_err();
        assert!(
            matches!(e, CameraError::UnprojectDidNotConverge { .. }),
            "{uv:?}: {e}"
        );
        assert!(cam.undistort_pixel(&uv).is_err());
    }
    let e = left_cam()
        .unproject(&Vector2::new(f64::NAN, 1.0))
        .unwrap_err();
    assert!(matches!(e, CameraError::NonFinitePixel { .. }));
    // A pixel that sees a ray beyond 90 degrees has no pinhole image.
    let wide = kb_wide();
    let e = wide.undistort_pixel(&Vector2::new(-0.5, -0.5)).unwrap_err();
    assert!(matches!(e, CameraError::NoPinholeImage { .. }), "{e}");
}

#[test]
fn monotonicity_check() {
    left_cam().radial_distortion_is_monotonic().unwrap();
    let wide = CameraModel::new(
        LensModel::BrownConrady,
        1280,
        960,
        500.0,
        500.0,
        639.5,
        479.5,
        &[0.0, -2.0, 0.0, 0.0, 0.0],
    )
    .unwrap();
    // r_d = r (1 - 2 r^4): r_d' = 1 - 10 r^4 = 0 at r = 0.1^(1/4).
    let e = wide.radial_distortion_is_monotonic().unwrap_err();
    let CameraError::DistortionFolds { fold, .. } = e else {
        panic!("{e}")
    };
    assert!((fold - 0.1f64.powf(0.25)).abs() < 1e-9, "{fold}");
    assert!(e.to_string().contains("0.562341"), "{e}");
    // Same lens on a small sensor (corner radius 0.25) passes.
    let small = CameraModel::new(
        LensModel::BrownConrady,
        200,
        150,
        500.0,
        500.0,
        99.5,
        74.5,
        &[0.0, -2.0, 0.0, 0.0, 0.0],
    )
    .unwrap();
    small.radial_distortion_is_monotonic().unwrap();
    // The KB lens folds at about 2.1 rad, before its image corners.
    assert!(kb_cam().radial_distortion_is_monotonic().is_err());
    kb_wide().radial_distortion_is_monotonic().unwrap();
}

#[test]
fn field_of_view_and_in_image() {
    let pin = CameraModel::new(
        LensModel::BrownConrady,
        640,
        480,
        400.0,
        400.0,
        319.5,
        239.5,
        &[0.0; 5],
    )
    .unwrap();
    let (h, v) = pin.field_of_view_deg();
    assert!(
        (h - 2.0 * (320.0f64 / 400.0).atan().to_degrees()).abs() < 1e-9,
        "{h}"
    );
    assert!(
        (v - 2.0 * (240.0f64 / 400.0).atan().to_degrees()).abs() < 1e-9,
        "{v}"
    );
    let (h, _) = left_cam().field_of_view_deg();
    assert!(
        h > 2.0 * (320.0f64 / 536.0).atan().to_degrees(),
        "barrel widens: {h}"
    );
    // The KB lens is clipped by its fold horizontally.
    let (h, v) = kb_cam().field_of_view_deg();
    assert!(h.is_finite() && v.is_finite() && h > 200.0, "{h} {v}");
    assert!(pin.in_image(&Vector2::new(-0.5, 479.5), 0.0));
    assert!(!pin.in_image(&Vector2::new(-0.6, 10.0), 0.0));
    assert!(!pin.in_image(&Vector2::new(2.0, 10.0), 3.0));
    assert!(pin.in_image(&Vector2::new(636.5, 10.0), 3.0));
    assert!(!pin.in_image(&Vector2::new(f64::NAN, 10.0), 0.0));
}

#[test]
fn records_and_params() {
    let cam = left_cam();
    let rec = cam.to_record();
    let json = serde_json::to_string(&rec).unwrap();
    assert!(json.contains("\"model\":\"brown-conrady\""), "{json}");
    let back: LensRecord = serde_json::from_str(&json).unwrap();
    assert_eq!(CameraModel::from_record(&back, 640, 480).unwrap(), cam);
    let kb: LensRecord = serde_json::from_str(
            r#"{"model":"kannala-brandt","fx":330,"fy":330,"cx":639.5,"cy":479.5,"distortion":[0.05,-0.01,0.002,-0.0005]}"#,
        )
        .unwrap();
    assert_eq!(CameraModel::from_record(&kb, 1280, 960).unwrap(), kb_cam());
    assert!(
        serde_json::from_str::<LensRecord>(
            r#"{"model":"kannala-brandt","fx":1,"fy":1,"cx":0,"cy":0,"distortion":[],"skew":0}"#
        )
        .is_err()
    );
    let short = LensRecord {
        distortion: vec![0.1],
        ..rec.clone()
    };
    assert!(CameraModel::from_record(&short, 640, 480).is_err());
    assert_eq!(LensModel::BrownConrady.param_names().len(), 9);
    assert_eq!(
        LensModel::KannalaBrandt.distortion_names(),
        &["k1", "k2", "k3", "k4"]
    );
    assert_eq!(LensModel::KannalaBrandt.num_params(), 8);
    let kbc = kb_cam();
    assert_eq!(kbc.params[8], 0.0);
    assert_eq!(kbc.param_slice().len(), 8);
    let p2 = kbc.with_params(&[1.0; 9]);
    assert_eq!(p2.params[8], 0.0);
    // Out of range for the closed-form models: refused by name, and a
    // solver's step out there (`with_params`, not validated) projects
    // nothing and finds no ray.
    for (lens, d, name) in [
        (LensModel::DoubleSphere, [0.0, 1.2], "alpha"),
        (LensModel::DoubleSphere, [-1.5, 0.5], "xi"),
        (LensModel::DoubleSphere, [1.5, 0.5], "xi"),
        (LensModel::Eucm, [0.5, -0.1], "beta"),
        (LensModel::Eucm, [-0.1, 1.0], "alpha"),
    ] {
        let e = CameraModel::new(lens, 640, 480, 300.0, 300.0, 319.5, 239.5, &d).unwrap_err();
        assert!(
            matches!(e, CameraError::OutOfRange { name: n, .. } if n == name),
            "{lens} {d:?}: {e}"
        );
        let ok = if lens == LensModel::Eucm {
            [0.5, 1.0]
        } else {
            [0.0, 0.5]
        };
        let c = CameraModel::new(lens, 640, 480, 300.0, 300.0, 319.5, 239.5, &ok)
            .unwrap()
            .with_params(&[300.0, 300.0, 319.5, 239.5, d[0], d[1]]);
        assert!(
            c.project(&Vec3::new(0.1, 0.0, 1.0)).is_none(),
            "{lens} {d:?}"
        );
        assert!(
            c.unproject(&Vector2::new(330.0, 240.0)).is_err(),
            "{lens} {d:?}"
        );
    }
    assert_eq!(p2.distortion(), &[1.0; 4]);
    assert_eq!(cam.distortion()[4], 0.2523);
}

#[test]
fn names_parsing() {
    assert_eq!(MAX_PARAMS, 12);
    for &m in LensModel::ALL {
        // The serde name is the file name; the parameter table starts with
        // the pinhole and ends with the distortion.
        let json = serde_json::to_string(&m).unwrap();
        assert_eq!(json, format!("\"{}\"", m.name()));
        assert_eq!(serde_json::from_str::<LensModel>(&json).unwrap(), m);
        assert_eq!(&m.param_names()[..4], &["fx", "fy", "cx", "cy"]);
        assert!(m.num_params() <= MAX_PARAMS);
        assert_eq!(m.num_distortion(), m.distortion_names().len());
        assert_eq!(m.to_string(), m.name());
        for h in m.hold_order() {
            assert!(m.distortion_names().contains(h), "{m}: hold {h}");
        }
        let names = [m.name(), m.cli_name()];
        for name in names.iter().chain(m.cli_aliases()) {
            assert_eq!(name.parse::<LensModel>().unwrap(), m);
        }
    }
    let (bc, kb) = (LensModel::BrownConrady, LensModel::KannalaBrandt);
    // Every name the CLI accepted before (`parse_model`).
    for (s, m) in [
        ("brown5", bc),
        ("brown-conrady", bc),
        ("brown", bc),
        ("kannala-brandt", kb),
        ("kb", kb),
        ("fisheye", kb),
    ] {
        assert_eq!(s.parse::<LensModel>().unwrap(), m, "{s}");
    }
    assert_eq!(bc.cli_name(), "brown5");
    assert_eq!(bc.hold_order(), &["k3", "k2"]);
    assert_eq!(kb.hold_order(), &["k4", "k3"]);
    let e = "pinhole".parse::<LensModel>().unwrap_err();
    assert_eq!(
        e.to_string(),
        "unknown lens model `pinhole` (use brown5, kannala-brandt, opencv8, double-sphere or eucm)"
    );
}
