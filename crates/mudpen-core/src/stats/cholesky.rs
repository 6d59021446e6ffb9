//! The lower Cholesky factor of a covariance matrix, for correlated normal draws.
//!
//! Written out rather than taken from `nalgebra::Cholesky` (a dependency of the crate): the
//! two sum the products of a row in different orders (here the sum of products is subtracted
//! once; nalgebra subtracts them one by one), so their factors differ in the last bits, and the
//! posterior's dispersed start (`mudpen posterior`, `data/posterior.csv`) was recorded with
//! this one. Measured: 87 of 140 random covariances of 1-14 dimensions (the test below) and 44
//! of the 91 entries of the shipped pilot's 13 × 13 factor (an ignored test in
//! `mudpen_io::posterior`) differ in some bit, so nalgebra's factor would move every walker's
//! start and change the shipped chain.

/// The lower Cholesky factor L (L Lᵀ = A) of a symmetric positive definite matrix, of which
/// only the lower triangle is read; `None` if it is not positive definite (a pivot not
/// finite and > 0).
///
/// ```
/// use mudpen_core::stats::cholesky_lower;
/// let l = cholesky_lower(&[vec![4.0, 0.0], vec![2.0, 2.0]]).unwrap();
/// assert_eq!(l, vec![vec![2.0, 0.0], vec![1.0, 1.0]]);
/// assert!(cholesky_lower(&[vec![-1.0]]).is_none());
/// ```
pub fn cholesky_lower(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let d = a.len();
    let mut l = vec![vec![0.0; d]; d];
    for i in 0..d {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            if i == j {
                let v = a[i][i] - s;
                if !(v.is_finite() && v > 0.0) {
                    return None;
                }
                l[i][i] = v.sqrt();
            } else {
                l[i][j] = (a[i][j] - s) / l[j][j];
            }
        }
    }
    Some(l)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seed::SplitMix64;
    use crate::stats::standard_normal;
    use nalgebra::DMatrix;

    /// A random covariance of dimension d: the sample covariance of 50 d correlated normal
    /// points (the pilot's estimate, in small), plus the pilot's 1e-12 floor.
    fn covariance(d: usize, rng: &mut SplitMix64) -> Vec<Vec<f64>> {
        let mix: Vec<f64> = (0..d * d).map(|_| standard_normal(rng)).collect();
        let n = 50 * d;
        let points: Vec<Vec<f64>> = (0..n)
            .map(|_| {
                let z: Vec<f64> = (0..d).map(|_| standard_normal(rng)).collect();
                (0..d)
                    .map(|i| (0..d).map(|j| mix[i * d + j] * z[j]).sum())
                    .collect()
            })
            .collect();
        let mut cov = vec![vec![0.0; d]; d];
        for i in 0..d {
            for j in 0..=i {
                let c: f64 = points.iter().map(|p| p[i] * p[j]).sum::<f64>() / (n - 1) as f64;
                cov[i][j] = c + if i == j { 1e-12 } else { 0.0 };
                cov[j][i] = cov[i][j];
            }
        }
        cov
    }

    /// nalgebra's factor of the same matrix, as rows.
    fn nalgebra_lower(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
        let d = a.len();
        let m = DMatrix::from_fn(d, d, |i, j| a[i.max(j)][i.min(j)]);
        let l = nalgebra::Cholesky::new(m)?.l();
        Some(
            (0..d)
                .map(|i| (0..d).map(|j| l[(i, j)]).collect())
                .collect(),
        )
    }

    /// On random covariances of the pilot's sizes, the factor is nalgebra's to rounding (a
    /// relative 1e-10 of the diagonal's root), and reproduces the matrix; the count of matrices whose
    /// factors differ in any bit is printed (`--nocapture`): it is why nalgebra's is not used.
    #[test]
    fn the_factor_is_nalgebras_to_rounding() {
        let mut rng = SplitMix64(2024);
        let (mut total, mut differ) = (0, 0);
        for d in [1, 2, 3, 5, 8, 13, 14] {
            for _ in 0..20 {
                let a = covariance(d, &mut rng);
                let ours = cholesky_lower(&a).expect("positive definite");
                let theirs = nalgebra_lower(&a).expect("positive definite");
                total += 1;
                differ += usize::from(ours != theirs);
                for i in 0..d {
                    let scale = a[i][i].sqrt();
                    for j in 0..=i {
                        let e = (ours[i][j] - theirs[i][j]).abs();
                        assert!(e <= 1e-10 * scale, "d {d} L[{i}][{j}]: {e}");
                        let back: f64 = (0..=j).map(|k| ours[i][k] * ours[j][k]).sum();
                        assert!((back - a[i][j]).abs() <= 1e-10 * a[i][i].max(a[j][j]));
                    }
                }
            }
        }
        println!("hand vs nalgebra Cholesky: {differ} of {total} factors differ in some bit");
        assert!(cholesky_lower(&[vec![1.0, 0.0], vec![2.0, 1.0]]).is_none());
    }
}
