//! The maximum-a-posteriori fit of the product's parameters: Gauss–Newton on
//!
//! ```text
//!   min_z  ½ Σ_j w_j (y_j − h_j(z))² + ½ |z|²,     θ = μ + σ ⊙ z
//! ```
//!
//! with z the parameters in units of the prior's standard deviation (a uniform prior's moments:
//! μ the range's middle, σ = (max − min)/√12), so the prior term is |z|². The posterior covariance
//! of z is the inverse of the Gauss–Newton Hessian JᵀWJ + I (the Laplace approximation).

/// A Gauss–Newton step from `z`: the residuals y − h(z), their Jacobian ∂h/∂z (one row per
/// observation) and weights w = 1/σ². Returns the step Δz and the posterior covariance
/// (JᵀWJ + I)⁻¹, or `None` if the system is not positive definite (a non-finite entry).
pub fn map_step(
    z: &[f64],
    residual: &[f64],
    jacobian: &[Vec<f64>],
    weight: &[f64],
) -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
    let n = z.len();
    let mut a = vec![vec![0.0; n]; n];
    let mut b: Vec<f64> = z.iter().map(|zi| -zi).collect();
    for i in 0..n {
        a[i][i] = 1.0;
    }
    for ((row, &r), &w) in jacobian.iter().zip(residual).zip(weight) {
        for i in 0..n {
            b[i] += w * row[i] * r;
            for j in 0..n {
                a[i][j] += w * row[i] * row[j];
            }
        }
    }
    let l = cholesky(&a)?;
    let step = solve(&l, &b);
    let covariance = (0..n)
        .map(|k| {
            let mut e = vec![0.0; n];
            e[k] = 1.0;
            solve(&l, &e)
        })
        .collect::<Vec<_>>();
    Some((step, covariance))
}

/// Rows whose errors are correlated with covariance `covariance` made independent of unit
/// variance (generalised least squares): L⁻¹ applied to the residuals and to each Jacobian
/// column, L Lᵀ = the covariance. `None` if the covariance is not positive definite.
pub fn whiten(residual: &[f64], jacobian: &[Vec<f64>], covariance: &[Vec<f64>]) -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
    let l = cholesky(covariance)?;
    let forward = |b: &[f64]| {
        let mut y = vec![0.0; b.len()];
        for i in 0..b.len() {
            y[i] = (b[i] - (0..i).map(|k| l[i][k] * y[k]).sum::<f64>()) / l[i][i];
        }
        y
    };
    let r = forward(residual);
    let n = jacobian.first().map_or(0, |row| row.len());
    let columns: Vec<Vec<f64>> = (0..n)
        .map(|c| forward(&jacobian.iter().map(|row| row[c]).collect::<Vec<_>>()))
        .collect();
    let rows = (0..residual.len())
        .map(|i| columns.iter().map(|col| col[i]).collect())
        .collect();
    Some((r, rows))
}

/// χ² of the data rows after the step `step`: Σ w (r − J Δz)², linearised about the point the
/// rows were taken at.
pub fn chi_square_after(residual: &[f64], jacobian: &[Vec<f64>], weight: &[f64], step: &[f64]) -> f64 {
    residual
        .iter()
        .zip(jacobian)
        .zip(weight)
        .map(|((r, row), w)| {
            let left = r - row.iter().zip(step).map(|(a, d)| a * d).sum::<f64>();
            w * left * left
        })
        .sum()
}

/// The factor by which the posterior covariance is widened when `chi_square` over `rows`
/// independent unit-variance rows is more than the data's stated error allows: χ²/n (the Birge
/// ratio) once it exceeds 1 + 3√(2/n), three standard deviations of χ²/n above its mean; else 1.
/// Data that disagree with the model (a stuck sensor, an unmodelled disturbance) widen the
/// intervals instead of narrowing them on a wrong answer.
pub fn inflation(chi_square: f64, rows: usize) -> f64 {
    if rows == 0 || !chi_square.is_finite() {
        return 1.0;
    }
    let n = rows as f64;
    let ratio = chi_square / n;
    if ratio > 1.0 + 3.0 * (2.0 / n).sqrt() {
        ratio
    } else {
        1.0
    }
}

/// The lower Cholesky factor of a symmetric positive-definite matrix.
fn cholesky(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = a.len();
    let mut l = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = a[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            if i == j {
                if !(s > 0.0 && s.is_finite()) {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    Some(l)
}

/// Solves L Lᵀ x = b.
fn solve(l: &[Vec<f64>], b: &[f64]) -> Vec<f64> {
    let n = b.len();
    let mut y = vec![0.0; n];
    for i in 0..n {
        y[i] = (b[i] - (0..i).map(|k| l[i][k] * y[k]).sum::<f64>()) / l[i][i];
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        x[i] = (y[i] - (i + 1..n).map(|k| l[k][i] * x[k]).sum::<f64>()) / l[i][i];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A linear problem is solved in one step, and its covariance is the closed form: one
    /// observation y = a z₀ + noise of weight w gives z = w a y/(1 + w a²), var = 1/(1 + w a²).
    #[test]
    fn one_step_solves_a_linear_problem_with_its_posterior() {
        let (a, w, y) = (3.0, 4.0, 6.0);
        let (step, cov) = map_step(&[0.0, 0.0], &[y], &[vec![a, 0.0]], &[w]).unwrap();
        assert!((step[0] - w * a * y / (1.0 + w * a * a)).abs() < 1e-12);
        assert!(
            step[1].abs() < 1e-15,
            "an unobserved parameter stays at the prior's mean"
        );
        assert!((cov[0][0] - 1.0 / (1.0 + w * a * a)).abs() < 1e-12);
        assert!((cov[1][1] - 1.0).abs() < 1e-12, "and keeps the prior's variance");
    }

    /// Two observations with fully shared error carry the information of one: whitened, the
    /// second row carries nothing beyond the first.
    #[test]
    fn correlated_rows_count_as_what_they_share() {
        let (a, var) = (2.0, 0.5);
        let independent = map_step(&[0.0], &[1.0, 1.0], &[vec![a], vec![a]], &[1.0 / var, 1.0 / var]).unwrap();
        let rho = 0.999_999;
        let cov = vec![vec![var, rho * var], vec![rho * var, var]];
        let (r, j) = whiten(&[1.0, 1.0], &[vec![a], vec![a]], &cov).unwrap();
        let shared = map_step(&[0.0], &r, &j, &[1.0, 1.0]).unwrap();
        let one = map_step(&[0.0], &[1.0], &[vec![a]], &[1.0 / var]).unwrap();
        assert!(
            (shared.1[0][0] - one.1[0][0]).abs() < 1e-4,
            "{} vs {}",
            shared.1[0][0],
            one.1[0][0]
        );
        assert!(independent.1[0][0] < 0.7 * one.1[0][0]);
    }

    /// Residuals as large as their stated error leave the covariance alone; ten times larger
    /// widen it by their mean square.
    #[test]
    fn only_data_beyond_their_stated_error_widen_the_posterior() {
        let rows = 40;
        let fitting: Vec<f64> = (0..rows).map(|i| if i % 2 == 0 { 1.0 } else { -1.0 }).collect();
        let jac = vec![vec![0.0]; rows];
        let w = vec![1.0; rows];
        let chi = chi_square_after(&fitting, &jac, &w, &[0.0]);
        assert!((chi - rows as f64).abs() < 1e-12);
        assert_eq!(inflation(chi, rows), 1.0);
        let off: Vec<f64> = fitting.iter().map(|r| 10.0 * r).collect();
        let chi = chi_square_after(&off, &jac, &w, &[0.0]);
        assert!((inflation(chi, rows) - 100.0).abs() < 1e-9);
        assert_eq!(inflation(f64::NAN, rows), 1.0);
        assert_eq!(inflation(5.0, 0), 1.0);
    }

    #[test]
    fn a_non_finite_jacobian_is_refused() {
        assert!(map_step(&[0.0], &[1.0], &[vec![f64::NAN]], &[1.0]).is_none());
    }
}
