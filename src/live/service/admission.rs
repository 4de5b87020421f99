//! Admission control: how many new hobs a step takes on, which it refuses, and when it sheds.

use super::*;
use std::collections::BTreeMap;
use std::time::Instant;

impl Admission {
    pub(super) fn new(max_hobs: usize, admit_below_load: f64, period_s: f64, threads: usize) -> Admission {
        Admission {
            threads,
            max_hobs,
            admit_below_load,
            period_s,
            cost_per_twin_s: None,
            overloaded_steps: 0,
            refused: BTreeMap::new(),
            pending: BTreeMap::new(),
            admissions_per_step: FIRST_ADMISSIONS_PER_STEP,
            busy_s: 0.0,
            admitted: 0,
            admitted_this_step: 0,
            arrivals: 0,
        }
    }

    /// A step period is over: how many new twins the next may take on, from how busy the rounds
    /// of this one were: twice as many if they used less than half of the budget, half as many
    /// if they overran it.
    pub(super) fn end_of_period(&mut self) {
        let budget_s = self.admit_below_load * self.period_s;
        if self.busy_s < 0.5 * budget_s {
            self.admissions_per_step = (2 * self.admissions_per_step).min(MAX_ADMISSIONS_PER_STEP);
        } else if self.busy_s > budget_s {
            self.admissions_per_step = (self.admissions_per_step / 2).max(1);
        }
        self.busy_s = 0.0;
        self.admitted_this_step = 0;
    }

    /// Whether another new twin may be taken on in this step period.
    pub(super) fn may_take_on_now(&self) -> bool {
        !self.admit_below_load.is_finite() || self.admitted_this_step < self.admissions_per_step
    }

    /// Whether one more hob fits beside `carried` twins; else why not.
    pub(super) fn room(&self, carried: usize) -> Result<(), String> {
        if carried >= self.max_hobs {
            return Err(format!(
                "refused: this service carries at most {} twins (max_hobs) and all are in use",
                self.max_hobs
            ));
        }
        // The first twin is always taken on: with none running, nothing is kept in real time by
        // refusing it.
        if let (Some(cost), true) = (self.cost_per_twin_s, carried > 0) {
            let load = (carried + 1) as f64 * cost / self.period_s;
            if load > self.admit_below_load {
                return Err(format!(
                    "refused: the {carried} twins this service carries take {:.0} % of each {:.3} s step \
                     ({:.1} ms each); one more would leave no headroom for real time",
                    100.0 * carried as f64 * cost / self.period_s,
                    self.period_s,
                    1e3 * cost
                ));
            }
        }
        Ok(())
    }

    pub(super) fn refuse(&mut self, id: &str, reason: String, dropped: u64, last_input: Instant) {
        tracing::warn!(hob = id, %reason, "hob not served");
        self.refused.insert(
            id.to_string(),
            Refused {
                reason,
                dropped_inputs: dropped,
                last_input,
                announced: None,
            },
        );
    }

    /// Learns the cost of a round of `periods` step periods (more than 1 after an overrun) that
    /// took `wall_s` for `stepped` of the `carried` twins, `solve_s` of it in the drivers (each
    /// driver's time in `apply_times_s`, on one thread per core); returns how many of the newest
    /// twins to shed: none unless rounds keep overrunning and the twins' measured cost exceeds
    /// the period.
    pub(super) fn after_step(
        &mut self,
        wall_s: f64,
        solve_s: f64,
        mut apply_times_s: Vec<f64>,
        stepped: usize,
        carried: usize,
        periods: f64,
    ) -> usize {
        self.busy_s += wall_s;
        if stepped > 0 && !apply_times_s.is_empty() {
            // The median driver, so that one twin's model build is not taken for every twin's
            // cost, shared by the threads; plus each twin's share of publishing. Per period: a
            // step after an overrun catches up several periods at once, which costs more but is
            // not the steady load.
            apply_times_s.sort_unstable_by(f64::total_cmp);
            let median = apply_times_s[apply_times_s.len() / 2];
            let threads = stepped.min(self.threads) as f64;
            let cost = (median / threads + (wall_s - solve_s).max(0.0) / stepped as f64) / periods.max(1.0);
            self.cost_per_twin_s = Some(match self.cost_per_twin_s {
                Some(old) => 0.7 * old + 0.3 * cost,
                None => cost,
            });
        }
        if wall_s > self.period_s {
            self.overloaded_steps += 1;
        } else {
            self.overloaded_steps = 0;
        }
        if self.overloaded_steps < SHED_AFTER_STEPS || carried == 0 || !self.admit_below_load.is_finite() {
            return 0;
        }
        let cost = self.cost_per_twin_s.unwrap_or(wall_s / carried as f64);
        if carried as f64 * cost <= self.period_s {
            // Overruns the twins' steady cost does not explain (a burst of admissions, a busy
            // machine): they pass, and shedding would not help.
            return 0;
        }
        self.overloaded_steps = 0;
        // The last twin is never shed: a service that cannot carry one gains nothing by it. At
        // most half at a time: just-placed products cost more for their first seconds (the
        // graded start), so the measured cost overstates the steady one after a burst of
        // placements; the next overruns shed more if it was not enough.
        let keep = ((self.admit_below_load * self.period_s / cost).floor() as usize).max(1);
        carried.saturating_sub(keep).min(carried / 2)
    }
}

/// Sheds the `count` newest twins, which the service could not carry in real time; returns their
/// keys, to undeclare.
pub(super) fn shed_newest(
    twins: &mut BTreeMap<String, HobTwin>,
    admission: &mut Admission,
    count: usize,
    wall_s: f64,
) -> Vec<DeclaredKeys> {
    let mut shed = Vec::new();
    let carried = twins.len();
    let mut newest: Vec<(u64, String)> = twins.iter().map(|(id, h)| (h.admitted, id.clone())).collect();
    newest.sort_unstable_by(|a, b| b.cmp(a));
    for (_, id) in newest.into_iter().take(count) {
        if let Some(hob) = twins.remove(&id) {
            let reason = format!(
                "shed: the {carried} twins this service carried took {wall_s:.3} s per {:.3} s step for {} \
                 steps in a row, so it gave up its {count} newest to keep real time for the rest",
                admission.period_s, SHED_AFTER_STEPS
            );
            admission.refuse(&id, reason, 0, hob.last_input);
            shed.push(hob.keys);
        }
    }
    shed
}
