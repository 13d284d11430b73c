//! Edge placement: every board edge lands where the true lens puts it
//! (area-coverage centroid and midpoint crossings, sharp, blurred and 8-bit).

use super::*;

#[derive(Debug, Default)]
struct EdgeStats {
    mass: Vec<f64>,
    mid_sharp: Vec<f64>,
    mid: Vec<f64>,
    mid8: Vec<f64>,
}

impl EdgeStats {
    fn summary(v: &[f64]) -> (f64, f64, f64) {
        let n = v.len().max(1) as f64;
        let mean = v.iter().sum::<f64>() / n;
        let mean_abs = v.iter().map(|e| e.abs()).sum::<f64>() / n;
        let max = v.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        (mean, mean_abs, max)
    }
}

/// Measures every board edge line (interior lines x = k s scanned along
/// image rows, y = j s along image columns) against its true position:
/// `mass` locates the edge by the integral of the profile (exact for box
/// filtering), `mid` by the linear-interpolated midpoint crossing.
fn measure_edges(
    b: &Checkerboard,
    pose: &Iso3,
    project: &dyn Fn([f64; 3]) -> Option<[f64; 2]>,
    sharp: &LinearImage,
    blurred: &LinearImage,
    blurred8: &GrayImage,
    f: &ImageFormation,
) -> EdgeStats {
    let s = b.square_m;
    let mut stats = EdgeStats::default();
    let images = Profiles {
        sharp,
        blurred,
        blurred8,
        f,
    };
    for axis in 0..2 {
        // axis 0: line x = k s (k in 0..cols), parametrised by y, scanned
        // along image rows; axis 1: line y = j s, scanned along columns.
        let (n_lines, n_other, n_scan) = if axis == 0 {
            (b.cols, b.rows, H)
        } else {
            (b.rows, b.cols, W)
        };
        for k in 0..n_lines {
            let line = k as f64 * s;
            let point = |t: f64| {
                let (x, y) = if axis == 0 { (line, t) } else { (t, line) };
                project_board(pose, project, x, y)
            };
            // Scan coordinate (v for axis 0, u for axis 1) along the line.
            let scan = |t: f64| point(t).map(|p| p[1 - axis]);
            let (t_lo, t_hi) = (-s, n_other as f64 * s);
            let (Some(a0), Some(a1)) = (scan(t_lo), scan(t_hi)) else {
                continue;
            };
            for row in 0..n_scan {
                let target = row as f64;
                if (target - a0) * (target - a1) > 0.0 {
                    continue;
                }
                // Bisection for the line parameter whose image is on this row.
                let (mut lo, mut hi) = (t_lo, t_hi);
                let increasing = a1 > a0;
                for _ in 0..80 {
                    let mid = 0.5 * (lo + hi);
                    let Some(sv) = scan(mid) else { break };
                    if (sv < target) == increasing {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                let t = 0.5 * (lo + hi);
                // Away from corners and from the pattern's outer edge.
                let frac = t / s - (t / s).round();
                if frac.abs() < 0.3 || t < -0.7 * s || t > (n_other as f64 - 0.3) * s {
                    continue;
                }
                let Some(p) = point(t) else { continue };
                let e_true = p[axis];
                // Square classes on the low and high side of the line.
                let j = (t / s).floor() as i64 + 1;
                let low_black = (k as i64 + j) % 2 == 0;
                record_crossing(&mut stats, &images, axis, k, row, e_true, low_black);
            }
        }
    }
    stats
}

/// The renders whose profiles are measured across each edge crossing.
struct Profiles<'a> {
    sharp: &'a LinearImage,
    blurred: &'a LinearImage,
    blurred8: &'a GrayImage,
    f: &'a ImageFormation,
}

/// Records where the sharp area centroid and the midpoint crossings of the
/// three renders put the crossing of line `k` with image row (axis 0) or
/// column (axis 1) `row`, against its true position `e_true` (the low side
/// black if `low_black`); crossings too near the image border are skipped.
fn record_crossing(
    stats: &mut EdgeStats,
    images: &Profiles,
    axis: usize,
    k: usize,
    row: u32,
    e_true: f64,
    low_black: bool,
) {
    let f = images.f;
    let contrast = f.white_level - f.black_level;
    let first = e_true.floor() as i64 - 4;
    let last = first + 9;
    if first < 0 || last >= if axis == 0 { W as i64 } else { H as i64 } {
        return;
    }
    let value = |i: i64| -> [f64; 3] {
        let (x, y) = if axis == 0 {
            (i as u32, row)
        } else {
            (row, i as u32)
        };
        let v = [
            images.sharp.get(x, y).map_or(f64::NAN, |v| v as f64),
            images.blurred.get(x, y).map_or(f64::NAN, |v| v as f64),
            images.blurred8.get_pixel(x, y)[0] as f64,
        ];
        // Normalised so that the low side is 0.
        v.map(|v| {
            let g = (v - f.black_level) / contrast;
            if low_black { g } else { 1.0 - g }
        })
    };
    let g: Vec<[f64; 3]> = (first..=last).map(value).collect();
    // Area: the 6 sharp pixels around the edge.
    let mass_window = &g[2..8];
    assert!(
        mass_window[0][0].abs() < 1e-4 && (mass_window[5][0] - 1.0).abs() < 1e-4,
        "axis {axis} line {k} row {row}: window ends not saturated: {g:?}"
    );
    let mass = (first + 7) as f64 + 0.5 - mass_window.iter().map(|x| x[0]).sum::<f64>();
    stats.mass.push(mass - e_true);
    let crossing = |channel: usize| {
        (0..9).find_map(|i| {
            let (g0, g1) = (g[i][channel], g[i + 1][channel]);
            (g0 < 0.5 && g1 >= 0.5).then(|| (first + i as i64) as f64 + (0.5 - g0) / (g1 - g0))
        })
    };
    for (channel, out) in [&mut stats.mid_sharp, &mut stats.mid, &mut stats.mid8]
        .into_iter()
        .enumerate()
    {
        if let Some(c) = crossing(channel) {
            out.push(c - e_true);
        }
    }
}

fn check_exactness(
    name: &str,
    pose: &Iso3,
    project: &dyn Fn([f64; 3]) -> Option<[f64; 2]>,
    rays: &RayMap,
) {
    let b = board();
    let f = ImageFormation::default();
    let sharp = render_board_linear(&b, pose, rays, &f, &RenderOptions::default());
    let blur_f = ImageFormation {
        blur_sigma_px: 0.8,
        ..f
    };
    let blurred = render_board_linear(&b, pose, rays, &blur_f, &RenderOptions::default());
    let stats = measure_edges(&b, pose, project, &sharp, &blurred, &blurred.to_gray(), &f);
    let (m_mean, m_abs, m_max) = EdgeStats::summary(&stats.mass);
    let (s_mean, s_abs, s_max) = EdgeStats::summary(&stats.mid_sharp);
    let (c_mean, c_abs, c_max) = EdgeStats::summary(&stats.mid);
    let (q_mean, q_abs, q_max) = EdgeStats::summary(&stats.mid8);
    println!(
        "{name}: {} edge crossings; sharp area-centroid err mean {m_mean:+.5} |.| {m_abs:.5} max {m_max:.5} px; \
         sharp midpoint err mean {s_mean:+.5} |.| {s_abs:.5} max {s_max:.5} px; \
         blurred midpoint err mean {c_mean:+.5} |.| {c_abs:.5} max {c_max:.5} px; \
         blurred 8-bit midpoint mean {q_mean:+.5} |.| {q_abs:.5} max {q_max:.5} px",
        stats.mass.len()
    );
    let count = stats.mass.len();
    assert!(count > 500, "{name}: too few edge crossings measured");
    assert!(
        [&stats.mid_sharp, &stats.mid, &stats.mid8]
            .iter()
            .all(|v| v.len() == count)
    );
    assert!(m_max < 0.01, "{name}: area-coverage edge error {m_max} px");
    assert!(
        m_mean.abs() < 0.002,
        "{name}: mean area edge bias {m_mean} px"
    );
    // Linear interpolation of a sharp (1 px ramp) profile is off by up to
    // ~0.09 px row by row, but not on average.
    assert!(
        s_mean.abs() < 0.02,
        "{name}: sharp midpoint crossing biased"
    );
    assert!(
        c_abs < 0.05 && c_mean.abs() < 0.01,
        "{name}: midpoint crossing off"
    );
    assert!(
        q_abs < 0.05 && q_mean.abs() < 0.01,
        "{name}: 8-bit midpoint crossing off"
    );
}

#[test]
fn edges_are_where_the_pinhole_puts_them() {
    let rays = RayMap::new(W, H, 4, pin_unproject);
    check_exactness("pinhole fronto", &fronto(), &pin_project, &rays);
    check_exactness("pinhole tilted", &tilted(), &pin_project, &rays);
}

#[test]
fn edges_are_where_the_distorted_lens_puts_them() {
    let rays = RayMap::new(W, H, 4, dist_unproject);
    // The image corners are beyond the distortion's fold: no rays there.
    assert!(rays.ray(0, 0).is_none());
    assert!(rays.valid_fraction() > 0.9 && rays.valid_fraction() < 1.0);
    let b = board();
    let wide = pose_looking_at(Vec3::new(-0.3, 0.25, -0.15), board_centre(&b), 0.24);
    check_exactness("k1=-0.2 fronto", &fronto(), &dist_project, &rays);
    check_exactness("k1=-0.2 tilted close", &wide, &dist_project, &rays);
    // Corners without rays render background.
    let f = ImageFormation::default();
    let img = render_board_linear(&b, &wide, &rays, &f, &RenderOptions::default());
    assert_eq!(img.get(0, 0), Some(f.background_level as f32));
}

#[test]
fn point_sampling_has_the_staircase_bias_that_analytic_coverage_removes() {
    // The reason for analytic coverage: on an axis-aligned edge, point
    // samples quantise the edge to 1/n px. (This test fails if the
    // analytic coverage is switched off or broken.)
    let b = board();
    let f = ImageFormation::default();
    let rays = RayMap::new(W, H, 4, pin_unproject);
    let pose = fronto();
    let point = render_board_linear(
        &b,
        &pose,
        &rays,
        &f,
        &RenderOptions {
            analytic_coverage: false,
            ..RenderOptions::default()
        },
    );
    let stats = measure_edges(
        &b,
        &pose,
        &pin_project,
        &point,
        &point,
        &point.to_gray(),
        &f,
    );
    let (_, _, max) = EdgeStats::summary(&stats.mass);
    println!("point sampling fronto: max mass edge error {max:.4} px");
    assert!(max > 0.02 && max <= 0.125 + 1e-6);
}
