//! Occlusion of the ball by capsules (finger segments): which capsules can
//! hide it, the ray of a pixel near the ball (a cubic fit of the lens's
//! inverse over the ball's neighbourhood), and the visible fraction of
//! every covered pixel.

use nalgebra::{SMatrix, SVector};

use super::raster::Coverage;
use super::silhouette::{project_dir, tangent_frame};
use super::{BallCamera, Capsule};
use crate::geometry::Vec3;

/// Rays closer than this to a capsule's surface at the camera (m) do not
/// count as hidden by it: a camera looks out of its own finger.
const SURFACE_TOL_M: f64 = 1e-4;

/// Sub-samples per axis in a pixel whose corners disagree.
const EDGE_SAMPLES: usize = 4;

/// The distance from the origin to the segment `a`-`b`.
pub(super) fn origin_to_segment(a: &Vec3, b: &Vec3) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 {
        (-a.dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * t).norm()
}

/// Where the ray `t d` (`t > 0`, `d` unit) enters the sphere (`c`, `r`).
fn sphere_entry(d: &Vec3, c: &Vec3, r: f64) -> Option<f64> {
    let b = d.dot(c);
    let h = b * b - (c.norm_squared() - r * r);
    (h >= 0.0).then(|| b - h.sqrt())
}

/// Where the ray `t d` from the camera (`d` unit) enters the capsule
/// (I. Quilez's ray-capsule test): the capsule lies inside the infinite
/// cylinder about its axis, so a ray that misses the cylinder misses it;
/// a ray entering the cylinder within the segment enters the capsule
/// there, one entering beyond an end enters (or misses) that end's sphere.
pub(super) fn capsule_entry(d: &Vec3, cap: &Capsule) -> Option<f64> {
    let r = cap.radius_m;
    let ba = cap.b - cap.a;
    let oa = -cap.a;
    let baba = ba.norm_squared();
    let bard = ba.dot(d);
    let baoa = ba.dot(&oa);
    let a = baba - bard * bard;
    if a <= 1e-12 * baba {
        // Along the axis (or a sphere): the nearer end sphere.
        let ends = [&cap.a, &cap.b].map(|c| sphere_entry(d, c, r).unwrap_or(f64::INFINITY));
        let t = ends[0].min(ends[1]);
        return t.is_finite().then_some(t);
    }
    let b = baba * d.dot(&oa) - baoa * bard;
    let c = baba * oa.norm_squared() - baoa * baoa - r * r * baba;
    let h = b * b - a * c;
    if h < 0.0 {
        return None;
    }
    let t = (-b - h.sqrt()) / a;
    let y = baoa + t * bard;
    if y > 0.0 && y < baba {
        return Some(t);
    }
    sphere_entry(d, if y <= 0.0 { &cap.a } else { &cap.b }, r)
}

/// The capsules (camera frame) that can hide part of a ball whose images
/// during the exposure lie within the cone of half-angle `half_angle`
/// about `axis` (unit) and nearer than `far` (m). A capsule around the
/// camera itself never hides anything (the camera looks out of it).
pub(super) fn relevant(
    caps: &[Capsule],
    axis: &Vec3,
    half_angle: f64,
    far: f64,
    out: &mut Vec<Front>,
) {
    out.clear();
    const SAMPLES: usize = 8;
    for cap in caps {
        if origin_to_segment(&cap.a, &cap.b) < cap.radius_m + SURFACE_TOL_M {
            continue;
        }
        // Sample the segment; each sample stands for a sphere that also
        // covers the stretch to its neighbours.
        let step = (cap.b - cap.a) / SAMPLES as f64;
        let r = cap.radius_m + 0.5 * step.norm();
        let hit = (0..=SAMPLES).any(|i| {
            let p = cap.a + step * i as f64;
            let dist = p.norm();
            if dist <= r {
                return true;
            }
            let angle = (p.dot(axis) / dist).clamp(-1.0, 1.0).acos();
            dist - r < far && angle - (r / dist).asin() < half_angle
        });
        if hit {
            out.push(Front::new(cap));
        }
    }
}

/// The ray of a pixel near the ball: a cubic in the pixel offset from
/// `uv0`, fitted to the true projections of a 5 x 5 grid of rays on the
/// tangent plane of `axis`, giving the ray `axis + a e1 + b e2`.
#[derive(Debug, Clone)]
pub(super) struct RayFit {
    axis: Vec3,
    e1: Vec3,
    e2: Vec3,
    uv0: [f64; 2],
    scale: f64,
    coef: [SVector<f64, 10>; 2],
}

fn monomials(x: f64, y: f64) -> SVector<f64, 10> {
    SVector::<f64, 10>::from([
        1.0,
        x,
        y,
        x * x,
        x * y,
        y * y,
        x * x * x,
        x * x * y,
        x * y * y,
        y * y * y,
    ])
}

impl RayFit {
    /// Fits the inverse over the cone of half-angle `half_angle` about
    /// `axis` (unit); `None` if too few of the grid's rays project.
    pub fn new(cam: &BallCamera, axis: &Vec3, half_angle: f64) -> Option<RayFit> {
        let (e1, e2) = tangent_frame(axis);
        let uv0 = project_dir(cam, axis)?;
        let span = half_angle.clamp(1e-4, 1.2).tan();
        let scale = (span * cam.model.fx().max(cam.model.fy())).max(1.0);
        let mut ata = SMatrix::<f64, 10, 10>::zeros();
        let mut atb = [SVector::<f64, 10>::zeros(); 2];
        let mut used = 0;
        for i in 0..5 {
            for j in 0..5 {
                let (a, b) = (span * (i as f64 - 2.0) / 2.0, span * (j as f64 - 2.0) / 2.0);
                let d = (axis + e1 * a + e2 * b).normalize();
                let Some(uv) = project_dir(cam, &d) else {
                    continue;
                };
                let m = monomials((uv[0] - uv0[0]) / scale, (uv[1] - uv0[1]) / scale);
                ata += m * m.transpose();
                atb[0] += m * (a / span);
                atb[1] += m * (b / span);
                used += 1;
            }
        }
        let chol = (used >= 16).then(|| ata.cholesky()).flatten()?;
        let coef = [chol.solve(&atb[0]) * span, chol.solve(&atb[1]) * span];
        Some(RayFit {
            axis: *axis,
            e1,
            e2,
            uv0,
            scale,
            coef,
        })
    }

    /// The unit ray of pixel `(u, v)`.
    #[inline]
    pub fn ray(&self, u: f64, v: f64) -> Vec3 {
        let m = monomials(
            (u - self.uv0[0]) / self.scale,
            (v - self.uv0[1]) / self.scale,
        );
        let (a, b) = (self.coef[0].dot(&m), self.coef[1].dot(&m));
        (self.axis + self.e1 * a + self.e2 * b).normalize()
    }
}

/// A capsule with what its ray test needs: the cone (about `dir`, cosine
/// `cos_reach`) outside which no ray from the camera meets it.
#[derive(Debug, Clone, Copy)]
pub(super) struct Front {
    cap: Capsule,
    dir: Vec3,
    cos_reach: f64,
}

impl Front {
    pub fn new(cap: &Capsule) -> Front {
        let mid = 0.5 * (cap.a + cap.b);
        let reach = 0.5 * (cap.b - cap.a).norm() + cap.radius_m;
        let dist = mid.norm();
        let (dir, cos_reach) = if dist > reach {
            (mid / dist, (1.0 - (reach / dist).powi(2)).sqrt())
        } else {
            (Vec3::z(), -1.0)
        };
        Front {
            cap: *cap,
            dir,
            cos_reach,
        }
    }
}

/// What hides the ball along a ray: the relevant capsules and the ball at
/// mid-exposure (centre, radius), camera frame.
pub(super) struct Occluders<'a> {
    pub fronts: &'a [Front],
    pub centre: Vec3,
    pub radius: f64,
}

impl Occluders<'_> {
    /// Whether a capsule hides the ball along the unit ray `d`.
    fn hidden(&self, d: &Vec3) -> bool {
        let along = d.dot(&self.centre);
        let miss2 = (self.centre - d * along).norm_squared();
        let t_ball = along - (self.radius * self.radius - miss2).max(0.0).sqrt();
        self.fronts.iter().any(|f| {
            d.dot(&f.dir) >= f.cos_reach
                && capsule_entry(d, &f.cap).is_some_and(|t| t > SURFACE_TOL_M && t < t_ball)
        })
    }
}

/// A pixel corner of the coverage grid: not yet looked at, or its ray
/// and whether the ball is hidden there.
#[derive(Debug, Clone, Copy, Default)]
pub(super) enum Corner {
    #[default]
    Unknown,
    /// No ray (outside the lens's valid region): nothing hidden.
    NoRay,
    Ray(Vec3, bool),
}

/// Scales every covered pixel of `cov` by the fraction of it that the
/// occluders leave visible. `origin` is the pixel `(u, v)` of grid corner
/// `(0, 0)`; `ray` gives the unit ray of a pixel (`None`: nothing there
/// to hide). Corners are tested first; a pixel whose four corners agree
/// is taken as wholly hidden or visible, the others are sub-sampled 4 x 4
/// (rays interpolated between the corners'). A capsule thinner than a
/// pixel between corners is missed.
pub(super) fn apply(
    cov: &mut Coverage,
    origin: [f64; 2],
    ray: &impl Fn(f64, f64) -> Option<Vec3>,
    occ: &Occluders<'_>,
    corners: &mut Vec<Corner>,
) -> bool {
    let mut any_hidden = false;
    let (w, h) = (cov.w, cov.h);
    corners.clear();
    corners.resize((w + 1) * (h + 1), Corner::Unknown);
    let mut corner = |x: usize, y: usize| {
        let c = &mut corners[y * (w + 1) + x];
        if let Corner::Unknown = c {
            *c = match ray(origin[0] + x as f64, origin[1] + y as f64) {
                Some(d) => Corner::Ray(d, occ.hidden(&d)),
                None => Corner::NoRay,
            };
        }
        *c
    };
    for y in 0..h {
        let Some((x0, x1)) = covered_span(cov, y) else {
            continue;
        };
        for x in x0..=x1 {
            let c = [
                corner(x, y),
                corner(x + 1, y),
                corner(x, y + 1),
                corner(x + 1, y + 1),
            ];
            let hidden = c.map(|k| matches!(k, Corner::Ray(_, true)));
            let vis = if hidden.iter().all(|&k| k) {
                0.0
            } else if hidden.iter().all(|&k| !k) {
                1.0
            } else {
                visible_fraction(&c, occ)
            };
            if vis < 1.0 && cov.at(x, y) > 0.0 {
                any_hidden = true;
            }
            *cov.at_mut(x, y) *= vis;
        }
    }
    any_hidden
}

/// The first and last covered pixel of row `y`.
fn covered_span(cov: &Coverage, y: usize) -> Option<(usize, usize)> {
    let first = (0..cov.w).find(|&x| cov.at(x, y) > 0.0)?;
    let last = (first..cov.w).rev().find(|&x| cov.at(x, y) > 0.0)?;
    Some((first, last))
}

/// The fraction of a pixel's 4 x 4 sub-samples not hidden, their rays
/// interpolated bilinearly between the corners' (`c`: top-left,
/// top-right, bottom-left, bottom-right; all with rays, or the pixel is
/// taken as visible where it has none).
fn visible_fraction(c: &[Corner; 4], occ: &Occluders<'_>) -> f32 {
    let [
        Corner::Ray(a, _),
        Corner::Ray(b, _),
        Corner::Ray(cc, _),
        Corner::Ray(d, _),
    ] = *c
    else {
        return 1.0;
    };
    let n = EDGE_SAMPLES;
    let mut seen = 0;
    for j in 0..n {
        let fy = (j as f64 + 0.5) / n as f64;
        let (left, right) = (a + (cc - a) * fy, b + (d - b) * fy);
        for i in 0..n {
            let fx = (i as f64 + 0.5) / n as f64;
            let r = (left + (right - left) * fx).normalize();
            seen += !occ.hidden(&r) as usize;
        }
    }
    seen as f32 / (n * n) as f32
}
