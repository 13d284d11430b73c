//! The light across a chessboard, from the mean level at its corners.
//!
//! At an X-corner the smoothed image's value is the mean of the white and
//! black levels times the light there (the pattern is point-symmetric), and
//! every corner of a board has the same mean reflectance: the corners'
//! values sample the light itself. A quadratic in the image (gradient and
//! vignetting across the board) fitted to them gives each corner's relative
//! light gradient `grad L / L` from the whole board, where one corner's own
//! window would have to separate it from its position.

use nalgebra::{SMatrix, SVector, Vector2};

/// Fewest corners the quadratic (6 coefficients) is fitted to.
const MIN_CORNERS: usize = 12;

/// `L(x, y) = k . (1, u, v, u^2, u v, v^2)` with `(u, v)` the image
/// coordinates centred and scaled to about `[-1, 1]`.
pub(crate) struct LightField {
    centre: Vector2<f64>,
    half: Vector2<f64>,
    k: SVector<f64, 6>,
}

impl LightField {
    /// Least-squares fit to `(corner pixel, mean level)` samples of an image
    /// `width x height`; `None` with too few corners, a degenerate spread,
    /// or a light that is not positive at every corner.
    pub(crate) fn fit(
        samples: &[(Vector2<f64>, f64)],
        width: usize,
        height: usize,
    ) -> Option<Self> {
        if samples.len() < MIN_CORNERS {
            return None;
        }
        let half = Vector2::new(width as f64, height as f64) / 2.0;
        let mut field = LightField {
            centre: half,
            half,
            k: SVector::zeros(),
        };
        let mut ata = SMatrix::<f64, 6, 6>::zeros();
        let mut atb = SVector::<f64, 6>::zeros();
        for (p, level) in samples {
            let b = field.basis(p);
            ata += b * b.transpose();
            atb += b * *level;
        }
        field.k = ata.cholesky()?.solve(&atb);
        samples
            .iter()
            .all(|(p, _)| field.level(p) > 0.0)
            .then_some(field)
    }

    fn basis(&self, p: &Vector2<f64>) -> SVector<f64, 6> {
        let (u, v) = (
            (p.x - self.centre.x) / self.half.x,
            (p.y - self.centre.y) / self.half.y,
        );
        SVector::from([1.0, u, v, u * u, u * v, v * v])
    }

    fn level(&self, p: &Vector2<f64>) -> f64 {
        self.basis(p).dot(&self.k)
    }

    /// `grad L / L` at `p`, per pixel.
    pub(crate) fn relative_gradient(&self, p: &Vector2<f64>) -> Vector2<f64> {
        let (u, v) = (
            (p.x - self.centre.x) / self.half.x,
            (p.y - self.centre.y) / self.half.y,
        );
        let k = &self.k;
        let du = k[1] + 2.0 * k[3] * u + k[4] * v;
        let dv = k[2] + k[4] * u + 2.0 * k[5] * v;
        Vector2::new(du / self.half.x, dv / self.half.y) / self.level(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A quadratic light is recovered exactly, gradient by finite
    /// differences of the true light.
    #[test]
    fn light_field_recovers_a_quadratic_light() {
        let light = |p: &Vector2<f64>| 120.0 + 0.2 * p.x - 0.1 * p.y - 4e-4 * (p.x - 150.0).powi(2);
        let samples: Vec<_> = (0..5)
            .flat_map(|r| {
                (0..7).map(move |c| Vector2::new(60.0 + 30.0 * c as f64, 40.0 + 25.0 * r as f64))
            })
            .map(|p| (p, light(&p)))
            .collect();
        let field = LightField::fit(&samples, 320, 200).unwrap();
        let p = Vector2::new(101.0, 77.0);
        let h = 1e-4;
        let fd = Vector2::new(
            light(&(p + Vector2::new(h, 0.0))) - light(&(p - Vector2::new(h, 0.0))),
            light(&(p + Vector2::new(0.0, h))) - light(&(p - Vector2::new(0.0, h))),
        ) / (2.0 * h * light(&p));
        assert!(
            (field.relative_gradient(&p) - fd).norm() < 1e-9,
            "{:?} vs {fd:?}",
            field.relative_gradient(&p)
        );
        assert!(LightField::fit(&samples[..8], 320, 200).is_none());
    }
}
