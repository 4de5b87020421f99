//! A round's stepping: each hob's new inputs applied to its driver, off the async executor, on one
//! blocking thread per core.

use super::*;

/// What a round's stepping did.
pub(super) struct Stepped {
    /// Inputs the drivers refused.
    pub(super) refused: u64,
    /// Forecasts that missed their step.
    pub(super) late_forecasts: u64,
    /// Drivers that had inputs to apply.
    pub(super) drivers: usize,
    /// Wall time (s) each driver that already had a twin took.
    pub(super) apply_times_s: Vec<f64>,
}

/// A hob's driver taken out for a round, its inputs, and the wall time (s) left of its share of
/// the period.
type Job = (String, HobDriver, Vec<HobInput>, f64);

/// Threads a round's drivers are spread over: one per core.
pub(super) fn step_threads() -> usize {
    static THREADS: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *THREADS.get_or_init(|| std::thread::available_parallelism().map_or(2, |n| n.get()))
}

/// Applies each hob's new inputs to its driver, stepping its twin, off the async executor on one
/// blocking thread per core.
pub(super) async fn step_all(
    twins: &mut BTreeMap<String, HobTwin>,
    arrived: Vec<(String, Vec<HobInput>)>,
    context: &DriverContext,
    period_s: f64,
) -> Stepped {
    let mut arrived: HashMap<String, Vec<HobInput>> = arrived.into_iter().collect();
    let mut jobs: Vec<Job> = Vec::new();
    let mut refused = 0;
    let mut late_forecasts = 0;
    for (id, hob) in twins.iter_mut() {
        let new = arrived.remove(id).unwrap_or_default();
        if new.is_empty() && hob.backlog.is_empty() {
            continue;
        }
        let mut inputs = std::mem::take(&mut hob.backlog);
        inputs.extend(new);
        let share_left_s = HOB_SHARE_OF_PERIOD * period_s - hob.stepping_s;
        // Its share of this period is spent, or what is left would not cover an input as costly
        // as its costliest last time (the first of a period always goes): its inputs wait.
        let spent = share_left_s <= 0.0 || (hob.stepping_s > 0.0 && share_left_s < hob.input_cost_s);
        if spent && hob.driver.twin().is_some() {
            hob.backlog = inputs;
            continue;
        }
        if inputs.len() > MAX_QUEUED_INPUTS {
            let excess = inputs.len() - MAX_QUEUED_INPUTS;
            inputs.truncate(MAX_QUEUED_INPUTS);
            hob.driver.rejected += excess as u64;
            refused += excess as u64;
            hob.driver.last_rejection = Some(format!(
                "{excess} inputs refused: more than {MAX_QUEUED_INPUTS} wait for the twin, whose clock is \
                 behind the hob's"
            ));
        }
        let placeholder = HobDriver::new(&hob.driver.scene);
        jobs.push((
            id.clone(),
            std::mem::replace(&mut hob.driver, placeholder),
            inputs,
            share_left_s.max(0.0),
        ));
    }
    let drivers = jobs.len();
    let mut apply_times_s = Vec::with_capacity(drivers);
    if jobs.is_empty() {
        return Stepped {
            refused,
            late_forecasts: 0,
            drivers,
            apply_times_s,
        };
    }
    let per_thread = drivers.div_ceil(step_threads());
    let run = |batch: Vec<Job>| {
        let context = context.clone();
        tokio::task::spawn_blocking(move || {
            batch
                .into_iter()
                .map(|(id, mut driver, inputs, share_s)| {
                    let (rejected, late) = (driver.rejected, driver.late_forecasts);
                    // A twin's first step (building it, and the model if it is the scene's first)
                    // is not what it costs per step after.
                    let had_twin = driver.twin().is_some();
                    let began = Instant::now();
                    let deadline = began + Duration::from_secs_f64(share_s);
                    let (mut steps, backlog, input_cost_s) = driver.apply_until(inputs, &context, deadline);
                    let apply_s = had_twin.then(|| began.elapsed().as_secs_f64());
                    let newly = (driver.rejected - rejected, driver.late_forecasts - late);
                    (id, driver, steps.pop(), newly, (apply_s, input_cost_s), backlog)
                })
                .collect::<Vec<_>>()
        })
    };
    let mut batches = Vec::new();
    while !jobs.is_empty() {
        let rest = jobs.split_off(per_thread.min(jobs.len()));
        batches.push(run(std::mem::replace(&mut jobs, rest)));
    }
    for batch in batches {
        let batch = match batch.await {
            Ok(batch) => batch,
            Err(e) => {
                tracing::error!("twin step task: {e}");
                continue;
            }
        };
        for (id, driver, fresh, (newly_refused, newly_late), (apply_s, input_cost_s), backlog) in batch {
            refused += newly_refused;
            late_forecasts += newly_late;
            apply_times_s.extend(apply_s);
            if let Some(hob) = twins.get_mut(&id) {
                hob.driver = driver;
                hob.fresh = fresh;
                hob.backlog = backlog;
                hob.stepping_s += apply_s.unwrap_or(0.0);
                hob.input_cost_s = if apply_s.is_some() { input_cost_s } else { 0.0 };
            }
        }
    }
    Stepped {
        refused,
        late_forecasts,
        drivers,
        apply_times_s,
    }
}
