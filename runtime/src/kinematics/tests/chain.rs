//! Chains: the geometric Jacobian against finite differences, and the
//! Panda FK against the recorded `O_T_EE`.

use super::*;

fn assert_jacobian_matches_fd(chain: &Chain, rng: &mut ChaCha8Rng, trials: usize) {
    let h = 1e-6;
    let mut jac = Matrix6xX::zeros(chain.dof());
    let mut worst: f64 = 0.0;
    for _ in 0..trials {
        let q = random_q(chain, rng, 0.0);
        let t = chain.jacobian_into(&q, &mut jac);
        let f = chain.forward(&q);
        assert!((t.translation.vector - f.translation.vector).norm() < 1e-14);
        assert!(rotation_angle(&(t.rotation.inverse() * f.rotation)) < 1e-12);
        for k in 0..chain.dof() {
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[k] += h;
            qm[k] -= h;
            let (tp, tm) = (chain.forward(&qp), chain.forward(&qm));
            let dv = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
            let dw = so3_log(&(tp.rotation * tm.rotation.inverse())) / (2.0 * h);
            let col = jac.column(k);
            let ev = (Vec3::new(col[0], col[1], col[2]) - dv).norm();
            let ew = (Vec3::new(col[3], col[4], col[5]) - dw).norm();
            worst = worst.max(ev).max(ew);
            assert!(
                ev < 1e-6 && ew < 1e-6,
                "{} -> {}, joint {} at q = {q:?}: linear error {ev:e}, angular error {ew:e}",
                chain.base_link(),
                chain.tip_link(),
                chain.joint_names()[k]
            );
        }
    }
    println!(
        "jacobian vs FD {} -> {} ({} dof): worst column error {worst:.2e}",
        chain.base_link(),
        chain.tip_link(),
        chain.dof()
    );
}

#[test]
fn jacobian_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let p = panda();
    let pc = p.chain("panda_link0", "panda_hand").unwrap();
    assert_eq!(pc.dof(), 7);
    assert_jacobian_matches_fd(
        &pc.with_tip_offset(Iso3::translation(0.0, 0.0, 0.1034)),
        &mut rng,
        20,
    );
    let c = chiba();
    let arm = c.chain("base_link", "tool").unwrap();
    assert_eq!(arm.dof(), 7);
    assert_jacobian_matches_fd(&arm, &mut rng, 20);
    let cam = c.chain("base_link", "thumb_tip_cam").unwrap();
    assert_eq!(cam.dof(), 10);
    assert_jacobian_matches_fd(&cam, &mut rng, 10);
    let toy = Robot::from_urdf_str(TEST_URDF, "toy.urdf").unwrap();
    assert_jacobian_matches_fd(&toy.chain("a", "e").unwrap(), &mut rng, 20);
    // jacobian() agrees with jacobian_into(), and a wrongly-sized
    // matrix is resized.
    let q = random_q(&arm, &mut rng, 0.0);
    let (_, j1) = arm.jacobian(&q);
    let mut j2 = Matrix6xX::zeros(3);
    arm.jacobian_into(&q, &mut j2);
    assert_eq!(j1, j2);
}

#[test]
fn panda_fk_reproduces_recorded_o_t_ee() {
    let p = panda();
    let chain = p
        .chain("panda_link0", "panda_hand")
        .unwrap()
        .with_tip_offset(Iso3::translation(0.0, 0.0, 0.1034));
    let (mut max_m, mut max_deg): (f64, f64) = (0.0, 0.0);
    let Some(poses) = crate::testdata::external(
        "franka_handeye_charuco/images_commit_0b9fe29/data/captured-data",
    ) else {
        return;
    };
    for i in 0..12 {
        let path = poses.join(format!("pose_{i:02}/data.json"));
        let text = std::fs::read_to_string(&path).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let q: Vec<f64> = v["joint_pose"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let m: Vec<f64> = v["O_T_EE"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let m: [f64; 16] = m.try_into().unwrap();
        let recorded = iso_from_row_major_4x4(&m);
        let fk = chain.forward_checked(&q).unwrap();
        let (deg, dist) = crate::geometry::pose_distance(&fk, &recorded);
        max_m = max_m.max(dist);
        max_deg = max_deg.max(deg);
        assert!(dist < 1e-5, "pose_{i:02}: position error {dist} m");
    }
    println!(
        "panda FK vs O_T_EE over 12 poses: max position error {max_m:.3e} m, \
             max rotation error {max_deg:.3e} deg"
    );
    assert!(max_deg < 1e-3, "rotation error {max_deg} deg");
}

/// Link-length errors: the twist columns against central differences of
/// `forward_with_links`, at random joints and random (nonzero) errors;
/// joint columns with errors applied against differences in q.
#[test]
fn link_length_columns_match_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let p = panda();
    let c = chiba();
    for chain in [
        p.chain("panda_link0", "panda_hand").unwrap(),
        c.chain("base_link", "tool").unwrap(),
    ] {
        let n = chain.dof();
        let links = (0..n)
            .filter(|&k| chain.link_direction(k).is_some())
            .count();
        assert!(links >= 3, "{links} links");
        let (mut jac, mut lj) = (Matrix6xX::zeros(n), Matrix6xX::zeros(n));
        let h = 1e-6;
        for _ in 0..10 {
            let q = random_q(&chain, &mut rng, 0.0);
            let dl: Vec<f64> = (0..n).map(|_| rng.random_range(-0.005..0.005)).collect();
            let t = chain.jacobian_with_links_into(&q, &dl, &mut jac, Some(&mut lj));
            assert!(
                (t.translation.vector - chain.forward_with_links(&q, &dl).translation.vector)
                    .norm()
                    < 1e-14
            );
            for k in 0..n {
                let (mut a, mut b) = (dl.clone(), dl.clone());
                a[k] += h;
                b[k] -= h;
                let (tp, tm) = (
                    chain.forward_with_links(&q, &a),
                    chain.forward_with_links(&q, &b),
                );
                let dv = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
                let dw = so3_log(&(tp.rotation * tm.rotation.inverse())) / (2.0 * h);
                let col = lj.column(k);
                let e = (Vec3::new(col[0], col[1], col[2]) - dv).norm() + dw.norm();
                assert!(e < 1e-6 && col[3] == 0.0, "link {k}: error {e:e}");
                let (mut qp, mut qm) = (q.clone(), q.clone());
                qp[k] += h;
                qm[k] -= h;
                let (tp, tm) = (
                    chain.forward_with_links(&qp, &dl),
                    chain.forward_with_links(&qm, &dl),
                );
                let dv = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
                let col = jac.column(k);
                assert!(
                    (Vec3::new(col[0], col[1], col[2]) - dv).norm() < 1e-6,
                    "joint {k}"
                );
            }
        }
    }
}

/// A chain with link-length errors built in is the same arm as the
/// nominal chain evaluated with them.
#[test]
fn a_chain_with_link_errors_built_in_matches_forward_with_links() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let chain = chiba().chain("base_link", "tool").unwrap();
    let dl: Vec<f64> = (0..chain.dof()).map(|k| 0.001 * k as f64).collect();
    let baked = chain.with_link_errors(&dl);
    for _ in 0..10 {
        let q = random_q(&chain, &mut rng, 0.0);
        let (a, b) = (baked.forward(&q), chain.forward_with_links(&q, &dl));
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-15);
        let d = chain.forward(&q).translation.vector - a.translation.vector;
        assert!(d.norm() > 1e-3, "the errors move the tool: {}", d.norm());
    }
}
