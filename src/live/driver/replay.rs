//! One hob's recorded inputs through its driver, in the order and grouping a live replay into
//! `hobtwin serve` delivers them (one message at a time, by log time): what `simulate --replay`
//! and the web view of a recording share, so both see the live twin's numbers.

use super::{DriverContext, DriverStep, HobDriver, HobInbox, InputTopic};

/// What the inputs did.
#[derive(Debug, Clone, Default)]
pub struct ReplayTally {
    /// The hob's input messages fed in.
    pub inputs: u64,
    /// Inputs refused (invalid payload, time going back, unknown scene, …) and the last reason.
    pub rejected: u64,
    pub last_rejection: Option<String>,
}

/// Feeds hob `hob`'s inputs among `messages` (topic, log time in ns, payload; in log-time order)
/// to a new driver. `on_steps` gets each message's log time, the twin steps it completed and the
/// driver after them; `progress` the index of every 64th message.
pub fn replay_hob<'m>(
    messages: impl IntoIterator<Item = (&'m str, u64, &'m [u8])>,
    hob: &str,
    prefix: &str,
    context: &DriverContext,
    mut on_steps: impl FnMut(u64, Vec<DriverStep>, &HobDriver),
    mut progress: impl FnMut(usize),
) -> (ReplayTally, HobDriver) {
    let mut inbox = HobInbox::default();
    let mut driver = HobDriver::new(&context.default_scene);
    let mut tally = ReplayTally::default();
    for (k, (topic_key, log_time_ns, data)) in messages.into_iter().enumerate() {
        if k % 64 == 0 {
            progress(k);
        }
        let Some((id, topic)) = InputTopic::parse_key(prefix, topic_key) else {
            continue;
        };
        if id != hob {
            continue;
        }
        tally.inputs += 1;
        inbox.file(topic, topic_key, data);
        let arrived = inbox.take();
        tally.rejected += arrived.rejected;
        if let Some(r) = arrived.rejections.last() {
            tally.last_rejection = Some(r.clone());
        }
        let refused = driver.rejected;
        let steps = driver.apply(arrived.inputs, context);
        tally.rejected += driver.rejected - refused;
        if driver.rejected > refused {
            tally.last_rejection = driver.last_rejection.clone();
        }
        if !steps.is_empty() {
            on_steps(log_time_ns, steps, &driver);
        }
    }
    (tally, driver)
}
