//! The bundle's uncertainty block: the map from the solver's covariance
//! into the parent frame (against finite differences), the refusal of a
//! covariance that is not one, schema 1 bundles, and the Mahalanobis
//! judgement of `tagan diff`.

use nalgebra::{DMatrix, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use tagan::bundle::uncertainty::{SolverIndices, mahalanobis_squared, pose_change};
use tagan::bundle::{Bundle, POSE_PARAMS, Uncertainty};
use tagan::geometry::{Iso3, iso_from_rotvec, perturb_left};
use tagan::rig::Rig;

fn rig() -> Rig {
    tagan_runtime::testdata::rig("chiba-mvhand")
}

fn shipped() -> Bundle {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("calibrations/chiba-mvhand.yaml");
    Bundle::load(&path, &rig()).unwrap()
}

/// A random symmetric positive definite `n x n` matrix.
fn random_spd(n: usize, rng: &mut ChaCha8Rng) -> DMatrix<f64> {
    let a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
    &a * a.transpose() + DMatrix::identity(n, n) * 0.1
}

/// The change of `parent_from_cam` in the bundle's parameters when the
/// solver perturbs `cam_from_parent` by `delta` (central differences give
/// the Jacobian the bundle's covariance must be mapped through).
#[test]
fn solver_covariance_maps_into_the_parent_frame_as_finite_differences_say() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..5 {
        let cam_from_parent = iso_from_rotvec(
            &nalgebra::Vector3::from_fn(|_, _| rng.random_range(-2.0..2.0)),
            &nalgebra::Vector3::from_fn(|_, _| rng.random_range(-1.5..1.5)),
        );
        let parent_from_cam = cam_from_parent.inverse();
        let h = 1e-6;
        let mut jac = DMatrix::<f64>::zeros(8, 8);
        for k in 0..6 {
            let step = |s: f64| {
                let d = Vector6::from_fn(|i, _| if i == k { s * h } else { 0.0 });
                perturb_left(&cam_from_parent, &d).inverse()
            };
            let (plus, minus) = (step(1.0), step(-1.0));
            let dp = pose_change(&parent_from_cam, &plus);
            let dm = pose_change(&parent_from_cam, &minus);
            for r in 0..6 {
                jac[(r, k)] = (dp[r] - dm[r]) / (2.0 * h);
            }
        }
        jac[(6, 6)] = 1.0;
        jac[(7, 7)] = 1.0;
        let solver = random_spd(8, &mut rng) * 1e-6;
        let expected = &jac * &solver * jac.transpose();
        let at = SolverIndices {
            pose: Some(0),
            lens: vec![("fx", 6), ("cx", 7)],
        };
        let u = Uncertainty::from_solver(&solver, &at, &cam_from_parent);
        let got = u.covariance.to_matrix();
        let err = (&got - &expected).amax() / expected.amax();
        assert!(err < 1e-6, "relative error {err:e}\n{got}\n{expected}");
        assert_eq!(
            u.covariance.params[..6],
            POSE_PARAMS.map(String::from),
            "the pose block first"
        );
        let sd = u.pose_std().unwrap();
        assert!((sd.translation_mm[1] - got[(1, 1)].sqrt()).abs() < 1e-12);
        assert!((u.lens_std("cx").unwrap() - got[(7, 7)].sqrt()).abs() < 1e-12);
        u.check(&["fx", "fy", "cx", "cy"]).unwrap();
    }
}

/// The shipped bundle's cameras carry a pose and lens uncertainty in the
/// parent frame, and it survives a write and a load.
#[test]
fn shipped_bundle_carries_parent_frame_uncertainty_that_round_trips() {
    let b = shipped();
    for c in &b.cameras {
        let u = c.uncertainty.as_ref().expect("a solved camera has one");
        assert!(u.pose_std().is_some(), "{}", c.name);
        for n in ["fx", "fy", "cx", "cy"] {
            assert!(u.lens_std(n).is_some_and(|s| s > 0.0), "{} {n}", c.name);
        }
    }
    let text = b.to_yaml().unwrap();
    let back = Bundle::from_yaml(&text, std::path::Path::new("<mem>")).unwrap();
    back.validate(&rig(), std::path::Path::new("<mem>"))
        .unwrap();
    assert_eq!(back, b);
}

/// Edits one camera's covariance and returns the load error.
fn refused(edit: impl FnOnce(&mut Uncertainty)) -> String {
    let mut b = shipped();
    let c = b.cameras.iter_mut().find(|c| c.name == "left_pad").unwrap();
    edit(c.uncertainty.as_mut().unwrap());
    let e = b
        .validate(&rig(), std::path::Path::new("bad.yaml"))
        .expect_err("a bad covariance is refused");
    let msg = e.to_string();
    assert!(msg.contains("left_pad"), "names the camera: {msg}");
    assert!(msg.contains("bad.yaml"), "names the file: {msg}");
    msg
}

#[test]
fn a_covariance_that_is_not_one_is_refused_naming_the_camera() {
    let msg = refused(|u| u.covariance.matrix[0][1] += 1e-3);
    assert!(msg.contains("not symmetric"), "{msg}");
    let msg = refused(|u| {
        // Symmetric, but a negative eigenvalue: a strong correlation > 1.
        let s = u.covariance.matrix[0][0].sqrt() * u.covariance.matrix[1][1].sqrt();
        u.covariance.matrix[0][1] = 3.0 * s;
        u.covariance.matrix[1][0] = 3.0 * s;
    });
    assert!(msg.contains("positive semi-definite"), "{msg}");
    let msg = refused(|u| {
        u.covariance.matrix.pop();
    });
    assert!(
        msg.contains("must be 14x14") || msg.contains("must be"),
        "{msg}"
    );
    let msg = refused(|u| {
        u.covariance.params.pop();
    });
    assert!(msg.contains("must be"), "{msg}");
    let msg = refused(|u| u.covariance.params[7] = "k9".into());
    assert!(msg.contains("k9"), "{msg}");
    let msg = refused(|u| u.translation_mm.as_mut().unwrap()[2] *= 2.0);
    assert!(msg.contains("translation_mm[2]"), "{msg}");
    let msg = refused(|u| u.covariance.matrix[3][3] = f64::NAN);
    assert!(msg.contains("non-finite"), "{msg}");
}

/// A schema 1 bundle (flat `std` keys, pose sigmas in the solver's frame)
/// loads: lens sigmas kept, pose sigmas dropped with a note saying why.
#[test]
fn a_schema_1_bundle_loads_with_its_pose_sigmas_dropped() {
    let rig = rig();
    let mut text = Bundle::nominal(&rig).to_yaml().unwrap();
    text = text.replace("schema_version: 2", "schema_version: 1");
    let old_std = "  std:\n    fx: 0.5\n    trans_x_mm: 0.1\n    rot_x_deg: 0.01\n";
    for parent in ["  parent: tool\n", "  parent: world\n"] {
        text = text.replace(parent, &format!("{parent}{old_std}"));
    }
    let path = std::path::Path::new("old.yaml");
    let b = Bundle::from_yaml(&text, path).unwrap();
    b.validate(&rig, path).unwrap();
    assert_eq!(b.schema_version, tagan::bundle::SCHEMA_VERSION);
    for c in &b.cameras {
        assert_eq!(c.lens_std("fx"), Some(0.5), "{}", c.name);
        assert!(c.pose_std().is_none(), "{}", c.name);
    }
    let notes = b.provenance.notes.unwrap_or_default();
    assert!(notes.contains("schema 1"), "{notes}");
    // A schema 2 bundle with the old key is refused, naming it.
    let bad = Bundle::nominal(&rig).to_yaml().unwrap().replacen(
        "  parent: tool\n",
        &format!("  parent: tool\n{old_std}"),
        1,
    );
    let e = Bundle::from_yaml(&bad, path)
        .unwrap()
        .validate(&rig, path)
        .unwrap_err();
    assert!(e.to_string().contains("std"), "{e}");
}

/// `b` with camera `name` changed by `delta`, in the camera's covariance
/// parameters (pose in the parent frame, then lens parameters).
fn changed(a: &Bundle, name: &str, delta: &nalgebra::DVector<f64>) -> Bundle {
    let mut b = a.clone();
    let c = b.cameras.iter_mut().find(|c| c.name == name).unwrap();
    let params = c.uncertainty.as_ref().unwrap().covariance.params.clone();
    let mut p: Iso3 = c.parent_from_cam.to_iso().unwrap();
    p.translation.vector += delta.fixed_rows::<3>(0) * 1e-3;
    let phi = delta.fixed_rows::<3>(3).map(f64::to_radians);
    p.rotation = tagan::geometry::so3_exp(&phi.into_owned()) * p.rotation;
    c.parent_from_cam = tagan::geometry::PoseRecord::from_iso(&p);
    let names = c.lens.model.param_names();
    for (i, param) in params.iter().enumerate().skip(6) {
        let k = names.iter().position(|n| n == param).unwrap();
        match k {
            0 => c.lens.fx += delta[i],
            1 => c.lens.fy += delta[i],
            2 => c.lens.cx += delta[i],
            3 => c.lens.cy += delta[i],
            _ => c.lens.distortion[k - 4] += delta[i],
        }
    }
    b
}

/// `tagan diff`'s judgement: a change of k sigma along a principal
/// direction of the combined covariance (both bundles' summed) is a
/// Mahalanobis distance of k, whatever the direction: 7 sigma along the
/// best-known direction is significant (the limit over the camera's 15
/// parameters is 5.9), 2 sigma along the worst-known one is not, though
/// the latter is far the larger change in every unit.
#[test]
fn diff_judges_a_change_by_the_combined_covariance() {
    let a = shipped();
    let name = "stereo_left";
    let cov = a
        .camera(name)
        .unwrap()
        .uncertainty
        .as_ref()
        .unwrap()
        .covariance
        .to_matrix();
    let combined = &cov * 2.0;
    let eig = nalgebra::SymmetricEigen::new(combined.clone());
    let (lo, hi) = (eig.eigenvalues.imin(), eig.eigenvalues.imax());
    let along = |k: usize, n_sigma: f64| {
        let delta = eig.eigenvectors.column(k) * (n_sigma * eig.eigenvalues[k].sqrt());
        let d = tagan::diff::diff(&a, &changed(&a, name, &delta)).unwrap();
        (delta, d.cameras[name].clone())
    };
    let (d_best, best) = along(lo, 7.0);
    let (d_worst, worst) = along(hi, 2.0);
    println!(
        "{name}: 7 sigma along the best-known direction (|change| {:.2e}): d = {:.3} (limit {:.2}, {} dof); 2 sigma along the worst-known (|change| {:.2e}): d = {:.3}",
        d_best.norm(),
        best.mahalanobis.unwrap(),
        best.mahalanobis_limit.unwrap(),
        best.mahalanobis_dof,
        d_worst.norm(),
        worst.mahalanobis.unwrap()
    );
    assert_eq!(best.mahalanobis_dof, cov.nrows());
    // Small rotations compose to first order only: 1 % of slack.
    assert!((best.mahalanobis.unwrap() - 7.0).abs() < 0.07, "{best:?}");
    assert!((worst.mahalanobis.unwrap() - 2.0).abs() < 0.02, "{worst:?}");
    assert!(best.significant);
    assert!(!worst.significant);
    assert!(d_worst.norm() > 10.0 * d_best.norm());
    // The same change judged against itself is zero.
    let same = tagan::diff::diff(&a, &a).unwrap();
    assert!(
        same.cameras
            .values()
            .all(|c| c.mahalanobis.is_some_and(|d| d < 1e-9))
    );
    let (d2, dof) = mahalanobis_squared(&d_best, &combined);
    assert_eq!(dof, cov.nrows());
    assert!((d2.sqrt() - 7.0).abs() < 1e-9);
}
