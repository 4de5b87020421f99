//! Closed-form reference solutions for verification.

/// Transient conduction in a slab 0 ≤ z ≤ L with constant properties, insulated at z = L and
/// exchanging heat with a medium at `t_inf` through a conductance `h` at z = 0 (Robin), starting
/// uniform at `t0`. Series solution (e.g. Incropera, plane wall with convection):
/// $$ \frac{T - T_\infty}{T_0 - T_\infty} = \sum_n C_n e^{-\lambda_n^2 \mathrm{Fo}} \cos\big(\lambda_n (L - z)/L\big),\quad
/// \lambda_n \tan\lambda_n = \mathrm{Bi},\quad C_n = \frac{4\sin\lambda_n}{2\lambda_n + \sin 2\lambda_n} $$
#[derive(Debug, Clone)]
pub struct RobinSlab {
    pub thickness_m: f64,
    /// Thermal diffusivity k/(ρc) (m²/s).
    pub diffusivity_m2_s: f64,
    pub conductivity_w_mk: f64,
    pub h_w_m2k: f64,
    pub t0: f64,
    pub t_inf: f64,
    eigenvalues: Vec<f64>,
}

impl RobinSlab {
    /// Prepares `terms` eigenvalues of the series.
    pub fn new(
        thickness_m: f64,
        conductivity_w_mk: f64,
        rho_c: f64,
        h_w_m2k: f64,
        t0: f64,
        t_inf: f64,
        terms: usize,
    ) -> Self {
        let bi = h_w_m2k * thickness_m / conductivity_w_mk;
        let eigenvalues = (0..terms)
            .map(|n| {
                // Root of f(λ) = λ sin λ − Bi cos λ in (nπ, nπ + π/2), by bisection.
                let (mut a, mut b) = (
                    n as f64 * std::f64::consts::PI,
                    n as f64 * std::f64::consts::PI + std::f64::consts::FRAC_PI_2,
                );
                let f = |x: f64| x * x.sin() - bi * x.cos();
                for _ in 0..200 {
                    let m = 0.5 * (a + b);
                    if f(a) * f(m) <= 0.0 {
                        b = m;
                    } else {
                        a = m;
                    }
                }
                0.5 * (a + b)
            })
            .collect();
        RobinSlab {
            thickness_m,
            diffusivity_m2_s: conductivity_w_mk / rho_c,
            conductivity_w_mk,
            h_w_m2k,
            t0,
            t_inf,
            eigenvalues,
        }
    }

    /// Temperature at height `z` (m) and time `t` (s).
    pub fn temperature(&self, z: f64, t: f64) -> f64 {
        let l = self.thickness_m;
        let fo = self.diffusivity_m2_s * t / (l * l);
        let theta: f64 = self
            .eigenvalues
            .iter()
            .map(|&lam| {
                let c = 4.0 * lam.sin() / (2.0 * lam + (2.0 * lam).sin());
                c * (-lam * lam * fo).exp() * (lam * (l - z) / l).cos()
            })
            .sum();
        self.t_inf + (self.t0 - self.t_inf) * theta
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_starts_at_initial_temperature_and_tends_to_the_medium() {
        let s = RobinSlab::new(0.02, 0.5, 3.5e6, 200.0, 296.55, 413.15, 200);
        assert!((s.temperature(0.012, 0.0) - 296.55).abs() < 0.05);
        assert!((s.temperature(0.01, 1e7) - 413.15).abs() < 1e-6);
        // The Robin condition: −k ∂T/∂z at z=0 equals h (T_inf − T(0)).
        let (t, dz) = (300.0, 1e-7);
        let grad = (s.temperature(dz, t) - s.temperature(0.0, t)) / dz;
        let flux = -0.5 * grad;
        let robin = 200.0 * (413.15 - s.temperature(0.0, t));
        assert!((flux - robin).abs() < 1e-4 * robin.abs(), "{flux} vs {robin}");
    }
}
