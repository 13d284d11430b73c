//! Inverse kinematics: random reachable poses, the posture term, and the
//! chiba workspace of catch poses.

use super::*;

fn ik_batch(name: &str, chain: &Chain, seed: u64, count: usize, opts: &IkOptions) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut ok = 0;
    let mut iters = Vec::new();
    let mut failures = Vec::new();
    let mut times = Vec::new();
    let mut restarted = 0;
    for _ in 0..count {
        let q_true = random_q(chain, &mut rng, 0.0);
        let target = chain.forward(&q_true);
        let mut seed_q: Vec<f64> = q_true
            .iter()
            .map(|v| v + rng.random_range(-0.6..=0.6))
            .collect();
        chain.clamp_joints(&mut seed_q);
        let start = Instant::now();
        let result = chain.inverse(&target, &seed_q, opts);
        times.push(start.elapsed().as_secs_f64() * 1e6);
        match result {
            Ok(sol) => {
                ok += 1;
                if sol.iterations > opts.max_iterations {
                    restarted += 1;
                }
                iters.push(sol.iterations);
                assert!(
                    chain.check_joints(&sol.q).is_ok(),
                    "{:?}",
                    chain.check_joints(&sol.q)
                );
                let fk = chain.forward(&sol.q);
                let (deg, m) = crate::geometry::pose_distance(&fk, &target);
                assert!(m <= opts.position_tolerance_m * 1.0001, "{m}");
                assert!(
                    deg.to_radians() <= opts.rotation_tolerance_rad * 1.0001,
                    "{deg}"
                );
            }
            Err(e) => failures.push(e.to_string()),
        }
    }
    times.sort_by(f64::total_cmp);
    iters.sort_unstable();
    let median = iters.get(iters.len() / 2).copied().unwrap_or(0);
    let max = iters.last().copied().unwrap_or(0);
    println!(
        "IK {name}: {ok}/{count} converged ({restarted} needed a restart), iterations median \
             {median} max {max}, time per solve median {:.0} us, p90 {:.0} us, max {:.0} us",
        times[times.len() / 2],
        times[times.len() * 9 / 10],
        times[times.len() - 1]
    );
    for f in &failures {
        println!("  failure: {f}");
    }
    assert_eq!(ok, count, "IK failures on {name}: {failures:?}");
}

#[test]
fn ik_converges_on_random_reachable_poses() {
    let p = panda();
    let pc = p
        .chain("panda_link0", "panda_hand")
        .unwrap()
        .with_tip_offset(Iso3::translation(0.0, 0.0, 0.1034));
    let c = chiba();
    let arm = c.chain("base_link", "tool").unwrap();
    let opts = IkOptions::default();
    ik_batch("panda", &pc, 11, 60, &opts);
    ik_batch("chiba", &arm, 12, 60, &opts);
    // With a posture term (toward the middle of the limits).
    let mid: Vec<f64> = (0..arm.dof())
        .map(|i| 0.5 * (arm.lower_limits()[i] + arm.upper_limits()[i]))
        .collect();
    let with_posture = IkOptions {
        posture: Some(mid),
        ..IkOptions::default()
    };
    ik_batch("chiba+posture", &arm, 13, 60, &with_posture);
}

#[test]
fn posture_term_moves_the_redundant_dof_only() {
    let c = chiba();
    let arm = c.chain("base_link", "tool").unwrap();
    let q0 = [0.3, 0.4, -0.2, 1.4, 0.3, 0.6, -0.2];
    let target = arm.forward(&q0);
    let posture = vec![0.0, 0.0, 1.0, 1.2, 0.0, 0.0, 0.0];
    let opts = IkOptions {
        posture: Some(posture.clone()),
        posture_gain: 0.2,
        max_iterations: 400,
        ..IkOptions::default()
    };
    let sol = arm.inverse(&target, &q0, &opts).unwrap();
    let dist = |q: &[f64]| -> f64 {
        q.iter()
            .zip(&posture)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt()
    };
    let (deg, m) = crate::geometry::pose_distance(&arm.forward(&sol.q), &target);
    assert!(m < 1e-6 && deg < 1e-3);
    // Starting at an exact solution, the pull must still not increase the
    // distance to the posture.
    assert!(
        dist(&sol.q) <= dist(&q0) + 1e-9,
        "{} vs {}",
        dist(&sol.q),
        dist(&q0)
    );
}

#[test]
fn chiba_workspace_reaches_catch_poses() {
    let c = chiba();
    let arm = c.chain("base_link", "tool").unwrap();
    // Palm facing up (tool z = +z), and sideways (tool z = +y / -y).
    let up = UnitQuaternion::identity();
    let side_left = UnitQuaternion::from_axis_angle(&Vec3::x_axis(), -std::f64::consts::FRAC_PI_2);
    let side_right = UnitQuaternion::from_axis_angle(&Vec3::x_axis(), std::f64::consts::FRAC_PI_2);
    let seeds: [[f64; 7]; 3] = [
        [0.0, 0.6, 0.0, 1.2, 0.0, 0.5, 0.0],
        [0.0, 0.8, 0.0, 0.6, 0.0, 0.3, 0.0],
        [0.5, 0.6, -0.5, 1.2, 0.5, 0.5, 0.5],
    ];
    let opts = IkOptions::default();
    let mut total = 0;
    let mut reached = 0;
    let mut misses = Vec::new();
    let start = Instant::now();
    // 0.5-0.7 m in front of the base (horizontal distance from the base
    // axis), within +-15 deg of straight ahead, 0.25-0.55 m high.
    for r in [0.5, 0.6, 0.7] {
        for az in [-15.0_f64, 0.0, 15.0] {
            let (x, y) = (r * az.to_radians().cos(), r * az.to_radians().sin());
            for z in [0.25, 0.4, 0.55] {
                for (label, orient) in [("up", up), ("+y", side_left), ("-y", side_right)] {
                    total += 1;
                    let mut ok = false;
                    // Rotation about the palm normal is free for a catch.
                    'spin: for spin in 0..8 {
                        let about_normal = UnitQuaternion::from_axis_angle(
                            &Vec3::z_axis(),
                            spin as f64 * std::f64::consts::FRAC_PI_4,
                        );
                        let target =
                            Iso3::from_parts(Translation3::new(x, y, z), orient * about_normal);
                        for s in &seeds {
                            if let Ok(sol) = arm.inverse(&target, s, &opts) {
                                assert!(arm.check_joints(&sol.q).is_ok());
                                ok = true;
                                break 'spin;
                            }
                        }
                    }
                    if ok {
                        reached += 1;
                    } else {
                        misses.push(format!("(r {r}, az {az}, z {z}) palm {label}"));
                    }
                }
            }
        }
    }
    println!(
        "chiba workspace: {reached}/{total} catch poses reached ({:.1} ms total); misses: {misses:?}",
        start.elapsed().as_secs_f64() * 1e3
    );
    assert_eq!(reached, total, "unreachable: {misses:?}");
}
