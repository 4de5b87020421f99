//! The column's residual, band Jacobian and moments at one iterate: the same energy and water
//! equations and boundary laws as the 2D twin's, per unit area.

use super::*;
use crate::numerics::stepping::StepWeights;
use crate::physics::energy::HeatRates;
use crate::physics::laws::free_face::FreeFaceVapour;
use crate::physics::material::water_enthalpy;
use crate::physics::moisture::{link_fluxes, LinkFluxes};
use crate::twin::Inputs;

/// Adds a water flux j(T, c) (kg/(m² s), with its derivatives) leaving the product from the water
/// volume of node (`ti`, `ci`), taking (λL + h_w) j of energy from the FE rows that volume's
/// energy is spread over (`rows`, as `Twin`'s `scatter_water_face`); returns (j, energy flux).
#[allow(clippy::too_many_arguments)] // the assembly's buffers, passed through
pub(super) fn outflow(
    flux: &mut [f64],
    jac: &mut Jacobian,
    theta: f64,
    (ti, ci): (usize, usize),
    rows: &CellRows,
    latent: f64,
    (j, j_t, j_c): (f64, f64, f64),
    (hw, cw): (f64, f64),
) -> (f64, f64) {
    let e = latent + hw;
    flux[ci] += j;
    jac.add(ci, ti, theta * j_t);
    jac.add(ci, ci, theta * j_c);
    for &(row, weight) in &rows.0 {
        flux[row] += weight * e * j;
        jac.add(row, ti, theta * weight * (e * j_t + cw * j));
        jac.add(row, ci, theta * weight * e * j_c);
    }
    (j, e * j)
}

impl ColumnTwin {
    /// Assembles moments, fluxes, the Jacobian (into `matrix`) and the residual at `u`; returns
    /// the heat rates (per unit area, except the hob's electrical power). With `freeze_product`
    /// (before placement) the product keeps its state: it waits off the pan at uniform
    /// temperature, where its equations are satisfied as they stand.
    pub(super) fn assemble(
        &mut self,
        u: &[f64],
        weights: StepWeights,
        h: f64,
        inputs: &Inputs,
        freeze_product: bool,
        need_jacobian: bool,
    ) -> HeatRates {
        let m = &self.model;
        let (ch, theta) = (weights.a0 / h, weights.theta);
        if need_jacobian {
            // The factors of an earlier step live in the same storage: they are gone.
            self.matrix.clear();
            self.factored_for = None;
        }
        // The shape's pull-back of conduction and links, and the faces' current area.
        let shape = self.shape.as_ref();
        let area = shape.map_or(1.0, |s| s.area_scale);
        let jac = &mut Jacobian {
            band: &mut self.matrix,
            on: need_jacobian,
        };
        let vapour = &mut self.vapour_rate_kg_m2s;
        vapour.fill(0.0);
        let (moment, flux) = (&mut self.work_moment, &mut self.work_flux);
        moment.fill(0.0);
        flux.fill(0.0);
        let mut rates = HeatRates::default();
        let placed = self.placed_at_s.is_some();
        // Resting after removal: both faces free, the bottom facing the plate's air.
        let on_pan = placed && self.removed_at_s.is_none();
        let contact = m.contact.scaled(self.contact_factor);
        let moisture = m.water.is_some();

        for (ei, e) in m.elements.iter().enumerate() {
            if e.product && freeze_product {
                continue;
            }
            let scales = shape.map_or([1.0; 3], |s| s.conduction_scale[ei]);
            let material = m.material(e.product);
            let t_e = e.temperature.map(|i| u[i]);
            let w_e = e.water.map_or([m.initial_water_kg_m3; 3], |w| w.map(|i| u[i]));
            for q in 0..3 {
                let (n, g, dz) = (&e.shape[q], &e.gradient[q], e.weight_m[q]);
                let (mut t, mut c, mut dt_dz) = (0.0, 0.0, 0.0);
                for a in 0..3 {
                    t += n[a] * t_e[a];
                    c += n[a] * w_e[a];
                    dt_dz += g[a] * t_e[a];
                }
                let s = material.state(t, c);
                let (enthalpy, capacity) = if e.product && moisture {
                    let (hw, cpw) = water_enthalpy(t);
                    (s.enthalpy_j_m3 - c * hw, s.heat_capacity_j_m3k - c * cpw)
                } else {
                    (s.enthalpy_j_m3, s.heat_capacity_j_m3k)
                };
                let scale = scales[q];
                let k = s.conductivity_w_mk * scale;
                for i in 0..3 {
                    moment[e.temperature[i]] += enthalpy * n[i] * dz;
                    flux[e.temperature[i]] += k * dt_dz * g[i] * dz;
                    if !need_jacobian {
                        continue;
                    }
                    for j in 0..3 {
                        jac.add(
                            e.temperature[i],
                            e.temperature[j],
                            (ch * capacity * n[i] * n[j]
                                + theta * (k * g[i] * g[j] + scale * s.conductivity_slope_w_mk2 * n[j] * dt_dz * g[i]))
                                * dz,
                        );
                    }
                    if let Some(w) = e.water {
                        for j in 0..3 {
                            jac.add(
                                e.temperature[i],
                                w[j],
                                theta * scale * s.conductivity_water_slope * n[j] * dt_dz * g[i] * dz,
                            );
                        }
                    }
                }
            }
        }

        let first = m.pan_nodes;
        if let (Some(w), false) = (&m.water, freeze_product) {
            let latent = w.law.latent_heat_j_kg;
            for (k, &volume) in w.volume_m.iter().enumerate() {
                let (ti, ci) = (m.temperature_index[first + k], m.water_index[k]);
                let (t, c) = (u[ti], u[ci]);
                let (hw, cw) = water_enthalpy(t);
                moment[ci] += volume * c;
                jac.add(ci, ci, ch * volume);
                // The enthalpy the water holds, V c h_w(T), and the boiling sink's (L + h_w) ṁ V.
                let (rate, rate_t, rate_c) = w.law.boiling_rate(t, c);
                let e = latent + hw;
                flux[ci] += volume * rate;
                vapour[k] = volume * rate;
                jac.add(ci, ti, theta * volume * rate_t);
                jac.add(ci, ci, theta * volume * rate_c);
                rates.boiling_kg_s += volume * rate;
                rates.evaporation_w += volume * e * rate;
                let stored = volume * c * hw;
                let sink = volume * e * rate;
                let d_t = ch * volume * c * cw + theta * volume * (cw * rate + e * rate_t);
                let d_c = ch * volume * hw + theta * volume * e * rate_c;
                for &(row, weight) in &w.cell_rows[k].0 {
                    moment[row] += weight * stored;
                    flux[row] += weight * sink;
                    jac.add(row, ti, weight * d_t);
                    jac.add(row, ci, weight * d_c);
                }
            }
            for (k, end) in self.link_ends.iter_mut().enumerate() {
                *end = w.law.link_end(u[m.water_index[k]], u[m.temperature_index[first + k]]);
            }
            for (l, (link, rows)) in w.links.iter().zip(&w.link_rows).enumerate() {
                let (ta_i, tb_i) = (m.temperature_index[first + link.a], m.temperature_index[first + link.b]);
                let (ca_i, cb_i) = (m.water_index[link.a], m.water_index[link.b]);
                let (ta, tb) = (u[ta_i], u[tb_i]);
                // With vapour in the pores, its latent heat L q_v joins the enthalpy carried.
                let LinkFluxes {
                    total: (q, dq),
                    vapour: (qv, dqv),
                } = match shape.and_then(|s| s.link_scale.get(l)) {
                    Some(&scale) => {
                        let scaled = WaterLink {
                            transmissibility_m: link.transmissibility_m * scale,
                            ..*link
                        };
                        link_fluxes(&w.law, &scaled, &self.link_ends[link.a], &self.link_ends[link.b], 0.0)
                    }
                    None => link_fluxes(&w.law, link, &self.link_ends[link.a], &self.link_ends[link.b], 0.0),
                };
                let (hw, cw) = water_enthalpy(0.5 * (ta + tb));
                flux[ca_i] += q;
                flux[cb_i] -= q;
                let cols = [ta_i, tb_i, ca_i, cb_i];
                let dq_local = [dq[2], dq[3], dq[0], dq[1]];
                let dqv_local = [dqv[2], dqv[3], dqv[0], dqv[1]];
                for (col, &d) in cols.iter().zip(&dq_local) {
                    jac.add(ca_i, *col, theta * d);
                    jac.add(cb_i, *col, -theta * d);
                }
                // The enthalpy h_w q + L q_v leaves cell a and enters cell b.
                let latent = w.law.latent_heat_j_kg;
                for &(row, weight_a, weight_b) in rows {
                    let weight = weight_a - weight_b;
                    flux[row] += weight * hw * q + weight * latent * qv;
                    for c in 0..4 {
                        let de = hw * dq_local[c] + latent * dqv_local[c] + if c < 2 { 0.5 * cw * q } else { 0.0 };
                        jac.add(row, cols[c], theta * weight * de);
                    }
                }
            }
        }

        if placed {
            // The top face: convection (Eq. 27) and, with water, evaporation to the room's air.
            let top = m.temperature_index[m.top_node()];
            let t = u[top];
            let h_top = area * m.h_w_m2k;
            flux[top] += h_top * (t - m.ambient_k);
            jac.add(top, top, theta * h_top);
            rates.product_air_loss_w += h_top * (t - m.ambient_k);
            if let Some(w) = m.water.as_ref().filter(|w| w.free_face_mass_transfer_m_s > 0.0) {
                let ci = *m.water_index.last().expect("product nodes");
                let c = u[ci];
                let free = FreeFaceVapour {
                    mass_transfer_m_s: w.free_face_mass_transfer_m_s,
                    air_vapour_density_kg_m3: w.air_vapour_density_kg_m3,
                };
                let (j, j_t, j_c) = free.flux(&w.law, t, c);
                let (mass, energy) = outflow(
                    flux,
                    jac,
                    theta,
                    (top, ci),
                    w.cell_rows.last().expect("product nodes"),
                    w.law.latent_heat_j_kg,
                    (area * j, area * j_t, area * j_c),
                    water_enthalpy(t),
                );
                *vapour.last_mut().expect("product nodes") += mass;
                rates.free_face_evaporation_kg_s += mass;
                rates.evaporation_w += energy;
            }
        }

        // The pan's bottom face, and its top face: the contact once the product is on it.
        let bottom = m.temperature_index[first];
        if m.pan_nodes > 0 {
            let t = u[0];
            flux[0] += m.pan_bottom_h_w_m2k * (t - m.ambient_k);
            jac.add(0, 0, theta * m.pan_bottom_h_w_m2k);
            rates.pan_air_loss_w += m.pan_bottom_h_w_m2k * (t - m.ambient_k);
            let pan_top = first - 1;
            if on_pan {
                let (q, dq) = contact.heat_flux(u[pan_top] - u[bottom]);
                let (q, dq) = (area * q, area * dq);
                flux[pan_top] += q;
                flux[bottom] -= q;
                jac.add(pan_top, pan_top, theta * dq);
                jac.add(pan_top, bottom, -theta * dq);
                jac.add(bottom, pan_top, -theta * dq);
                jac.add(bottom, bottom, theta * dq);
                rates.contact_w += q;
            } else {
                let t = u[pan_top];
                flux[pan_top] += m.h_w_m2k * (t - m.ambient_k);
                jac.add(pan_top, pan_top, theta * m.h_w_m2k);
                rates.pan_air_loss_w += m.h_w_m2k * (t - m.ambient_k);
            }
        } else if let (true, Some(pan_k)) = (on_pan, inputs.pan_temperature_k.or(m.prescribed_pan_k)) {
            let (q, dq) = contact.heat_flux(pan_k - u[bottom]);
            let (q, dq) = (area * q, area * dq);
            flux[bottom] -= q;
            jac.add(bottom, bottom, theta * dq);
            rates.prescribed_contact_w += q;
            rates.contact_w += q;
        }
        // Resting: the bottom face convects to the room, as `Twin`'s `rest_on_plate`.
        if placed && !on_pan {
            let t = u[bottom];
            let h_bottom = area * m.h_w_m2k;
            flux[bottom] += h_bottom * (t - m.ambient_k);
            jac.add(bottom, bottom, theta * h_bottom);
            rates.product_air_loss_w += h_bottom * (t - m.ambient_k);
        }
        // Evaporation at the contact (Eqs. 25–26): with water, a mass flux q_evap s(c)/L.
        if let (true, Some(law)) = (on_pan, &m.evaporation) {
            let t = u[bottom];
            match &m.water {
                Some(w) => {
                    let ci = m.water_index[0];
                    let latent = law.latent_heat_j_kg;
                    let (q, dq) = law.heat_flux(t);
                    let (q, dq) = (area * q, area * dq);
                    let (a, da) = w.law.availability(u[ci]);
                    let (mass, energy) = outflow(
                        flux,
                        jac,
                        theta,
                        (bottom, ci),
                        &w.cell_rows[0],
                        latent,
                        (q * a / latent, dq * a / latent, q * da / latent),
                        water_enthalpy(t),
                    );
                    vapour[0] += mass;
                    rates.contact_evaporation_kg_s += mass;
                    rates.evaporation_w += energy;
                }
                None => {
                    let (q, dq) = law.heat_flux(t);
                    let (q, dq) = (area * q, area * dq);
                    flux[bottom] += q;
                    jac.add(bottom, bottom, theta * dq);
                    rates.evaporation_w += q;
                }
            }
        }

        if let Some(hob) = &m.hob {
            let (power, slope) = hob.control.power_or_measured(inputs.power_w, self.target_k, u[0]);
            rates.hob_w = power;
            rates.deposited_w = hob.efficiency * power * hob.per_area;
            // ∂/∂T_sensor of the power: a column at the sensor (the pan's bottom node), in the
            // band when the pan's rows reach it, else a rank-one term u e₀ᵀ for Sherman–Morrison.
            self.power_column_active = slope != 0.0 && !m.sensor_column_in_band;
            for (i, &w) in hob.power_weights.iter().enumerate() {
                flux[i] -= hob.efficiency * power * w;
                let entry = -theta * hob.efficiency * slope * w;
                if m.sensor_column_in_band {
                    jac.add(i, 0, entry);
                } else {
                    self.power_column[i] = entry;
                }
            }
        }

        for i in 0..u.len() {
            self.residual[i] = ch * moment[i] + theta * flux[i] + self.history[i];
        }
        if freeze_product {
            // Identity rows, zero residuals: the product's unknowns keep their values, and its
            // moments and fluxes are those of the last state.
            let product = (first..m.node_z.len()).map(|k| m.temperature_index[k]);
            for i in product.chain(m.water_index.iter().copied()) {
                jac.add(i, i, 1.0);
                self.residual[i] = 0.0;
                moment[i] = self.moment[i];
                flux[i] = self.flux[i];
            }
        }
        rates
    }
}
