//! The pan's energy balance as a measurement of the heat the food draws (issue #24).
//!
//! Lumped, the pan obeys C dT/dt = ηW − L(T) − Q_food, so from the measured thermocouple T(t)
//! and power W(t) the heat into the food since a time t₀ is
//!
//! ```text
//!   E(t) = ∫ ηW dt − ∫ L(T) dt − C (T(t) − T(t₀)),   L(T) = (k_bottom + k_top + k_side)(T − T_air)
//! ```
//!
//! with C = ρ c π R² e the pan's heat capacity (J/K), k_bottom = h_glass π R² its loss to the hob
//! glass (the scene's calibrated `air.pan_bottom_h_w_m2k`), k_top = h_w (π R² − A_product) while
//! the product covers part of it (π R² before) and k_side = h_w 2π R e (W/K). The lumped form is
//! not the distributed pan: the thermocouple sits under the product, where the pan is cooler than
//! at its rim, so E(t) differs from the heat across the contact by a few % late in the cook and
//! more just after placement. The estimator carries that structural part by the same balance on the
//! nominal twin's own simulated pan (`Estimator`, docs/model.md "the product in the pan").

use crate::scene::{PanConfig, Scene};

/// The lumped constants of a scene's simulated pan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanBalance {
    /// C, heat capacity (J/K).
    pub capacity_j_k: f64,
    /// ηW: efficiency of the hob (–).
    pub efficiency: f64,
    /// η W_max, the most the hob can put into the pan (W).
    pub max_supply_w: f64,
    /// k_bottom, loss to the hob glass (W/K).
    pub bottom_w_k: f64,
    /// Convective loss of the empty pan's top and side (W/K).
    pub open_w_k: f64,
    /// Convective loss of the top and side with the product on it (W/K).
    pub covered_w_k: f64,
    /// T_air (°C).
    pub air_c: f64,
}

impl PanBalance {
    /// The balance of `scene`'s simulated pan and hob; `None` for a prescribed pan or no hob.
    pub fn of(scene: &Scene) -> Option<PanBalance> {
        let PanConfig::Simulated {
            radius_m,
            thickness_m,
            density_kg_m3,
            specific_heat_j_kgk,
            ..
        } = scene.pan
        else {
            return None;
        };
        let hob = scene.hob.as_ref()?;
        let area = std::f64::consts::PI * radius_m * radius_m;
        let footprint = std::f64::consts::PI * scene.product.radius_m.powi(2);
        let side = 2.0 * std::f64::consts::PI * radius_m * thickness_m;
        let h = scene.air.h_w_m2k;
        Some(PanBalance {
            capacity_j_k: density_kg_m3 * specific_heat_j_kgk * area * thickness_m,
            efficiency: hob.efficiency,
            max_supply_w: hob.efficiency * hob.max_power_w,
            bottom_w_k: scene.air.pan_bottom_h_w_m2k.unwrap_or(h) * area,
            open_w_k: h * (area + side),
            covered_w_k: h * ((area - footprint).max(0.0) + side),
            air_c: scene.air.temperature_c,
        })
    }
}

/// The running balance of one pan: heat into the food and the glass loss since switch-on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanLedger {
    balance: PanBalance,
    last: Option<(f64, f64, f64)>,
    /// ∫ ηW − L(T) dt − C (T − T_first) since the first sample (J): the heat into the food.
    pub food_j: f64,
    /// B = ∫ k_bottom (T − T_air) dt since the first sample (J): the glass loss, whose factor is
    /// uncertain.
    pub glass_j: f64,
    first_c: Option<f64>,
}

impl PanLedger {
    pub fn new(balance: PanBalance) -> PanLedger {
        PanLedger {
            balance,
            last: None,
            food_j: 0.0,
            glass_j: 0.0,
            first_c: None,
        }
    }

    /// Books the sample at `time_s` (s): pan `pan_c` (°C), power `power_w` (W) over the interval
    /// since the last sample (the power a hob reports is what it drew since), the product on the
    /// pan or not. Trapezoidal in T.
    pub fn add(&mut self, time_s: f64, pan_c: f64, power_w: f64, covered: bool) {
        let b = &self.balance;
        self.first_c.get_or_insert(pan_c);
        if let Some((t0, pan0, _)) = self.last {
            let dt = time_s - t0;
            let mean = 0.5 * (pan0 + pan_c) - b.air_c;
            let convective = if covered { b.covered_w_k } else { b.open_w_k };
            let glass = b.bottom_w_k * mean * dt;
            self.glass_j += glass;
            self.food_j += b.efficiency * power_w * dt - glass - convective * mean * dt;
        }
        self.last = Some((time_s, pan_c, power_w));
    }

    /// The heat into the food since the first sample (J): the booked supply less the pan's
    /// stored heat C (T − T_first).
    pub fn food_since_first_j(&self) -> f64 {
        match (self.last, self.first_c) {
            (Some((_, pan_c, _)), Some(first)) => self.food_j - self.balance.capacity_j_k * (pan_c - first),
            _ => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn balance() -> PanBalance {
        PanBalance {
            capacity_j_k: 400.0,
            efficiency: 1.0,
            max_supply_w: 2000.0,
            bottom_w_k: 1.0,
            open_w_k: 0.5,
            covered_w_k: 0.25,
            air_c: 25.0,
        }
    }

    /// A pan heated at constant power with no food: the balance closes on the lumped ODE's exact
    /// solution, T(t) = T_∞ − (T_∞ − T₀) e^{−kt/C}.
    #[test]
    fn an_empty_lumped_pan_draws_no_heat_for_the_food() {
        let b = balance();
        let (k, w) = (b.bottom_w_k + b.open_w_k, 300.0);
        let t_inf = b.air_c + w / k;
        let mut ledger = PanLedger::new(b);
        let mut peak = 0.0_f64;
        for i in 0..=2000 {
            let t = 0.5 * i as f64;
            let pan = t_inf - (t_inf - b.air_c) * (-k * t / b.capacity_j_k).exp();
            ledger.add(t, pan, w, false);
            peak = peak.max(ledger.food_since_first_j().abs());
        }
        // Trapezoidal error only: ≪ the 300 kJ supplied.
        assert!(peak < 5.0, "food heat of an empty pan {peak} J");
    }

    /// Food drawing a constant 100 W from a pan held at a constant temperature: the balance
    /// finds 100 W.
    #[test]
    fn heat_drawn_at_a_held_temperature_is_the_power_less_the_losses() {
        let b = balance();
        let pan = 140.0;
        let losses = (b.bottom_w_k + b.covered_w_k) * (pan - b.air_c);
        let mut ledger = PanLedger::new(b);
        for i in 0..=600 {
            ledger.add(i as f64, pan, losses + 100.0, true);
        }
        assert!((ledger.food_since_first_j() - 60_000.0).abs() < 1e-6);
        assert!((ledger.glass_j - 600.0 * b.bottom_w_k * (pan - b.air_c)).abs() < 1e-6);
    }
}
