//! The driver's unit tests: input keys, source clocks and the forecasts' lag.

use super::*;

#[test]
fn input_keys_name_the_hob_and_topic() {
    assert_eq!(
        InputTopic::parse_key("", "hob/a1/pan/temperature"),
        Some(("a1", InputTopic::PanTemperature))
    );
    assert_eq!(
        InputTopic::parse_key("lab/", "lab/hob/7/event"),
        Some(("7", InputTopic::Event))
    );
    assert_eq!(InputTopic::parse_key("lab/", "hob/7/event"), None);
    assert_eq!(InputTopic::parse_key("", "hob/7/unknown"), None);
}

/// Goal: with [`LateForecasts::Later`] the step a forecast is due at does not wait for a
/// forecast no thread has made: it steps on without it, counts it late, and a later step
/// publishes it once made; with [`LateForecasts::Wait`] the due step makes it itself.
#[test]
fn a_step_waits_for_a_late_forecast_only_when_told_to() {
    let scene = crate::scene::Scene::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/twin-config/burger-f2-heat-only.toml"
    ))
    .unwrap()
    .refined_in(crate::scene::Refinement::Mesh, 0.5);
    let lag_s = scene.doneness.forecast_lag_s;
    assert!(lag_s >= 1.0, "the scene's lag spans a step: {lag_s} s");
    let (pool, asked) = ForecastPool::without_threads();
    let context = |late_forecasts| DriverContext {
        scenes: Arc::new(BTreeMap::from([("burger-f2".to_string(), scene.clone())])),
        default_scene: "burger-f2".into(),
        input: InputChoice::Auto,
        step_s: 1.0,
        models: Default::default(),
        forecast_interval_s: Some(600.0),
        forecasts: Some(pool.clone()),
        late_forecasts,
    };
    let pan = |t: f64| HobInput::Pan {
        temperature_c: 137.0,
        source_time_s: t,
    };
    let placed = HobInput::Event(crate::live::payload::Event {
        event: crate::live::payload::EventKind::Placed,
        scene: None,
        source_time_s: 0.0,
    });
    let forecast_at = |driver: &mut HobDriver, ctx: &DriverContext, t: f64| {
        let steps = driver.apply(vec![pan(t)], ctx);
        let step = steps.last().expect("a sample a step on is a step");
        step.doneness.expect("a placed product has doneness").forecast.is_some()
    };

    let later = context(LateForecasts::Later);
    let mut driver = HobDriver::new("burger-f2");
    driver.apply(vec![pan(0.0), placed.clone()], &later);
    let first = (1..=(lag_s.ceil() as i32 + 3)).map(|k| forecast_at(&mut driver, &later, k as f64));
    assert!(
        !first.into_iter().any(|f| f),
        "no one made the forecast, and no step waited for it"
    );
    assert_eq!(driver.late_forecasts, 1, "counted once, at the step it was due");
    let pending = asked.try_recv().expect("the forecast went to the threads");
    assert!(pending.make(), "no one had begun it");
    let t = lag_s.ceil() + 4.0;
    assert!(
        forecast_at(&mut driver, &later, t),
        "the next step publishes it once made"
    );

    let wait = context(LateForecasts::Wait);
    let mut driver = HobDriver::new("burger-f2");
    driver.apply(vec![pan(0.0), placed], &wait);
    // Asked for at the first step after placement, due a lag later.
    let due = lag_s.ceil() as usize + 1;
    let published: Vec<bool> = (1..=due).map(|k| forecast_at(&mut driver, &wait, k as f64)).collect();
    assert_eq!(
        published.iter().position(|&f| f),
        Some(due - 1),
        "the due step made it itself: {published:?}"
    );
    assert_eq!(driver.late_forecasts, 0);
}

#[test]
fn a_reset_event_restarts_the_source_clocks() {
    let mut inbox = HobInbox::default();
    let pan = |t: f64| format!(r#"{{"temperature_c": 140.0, "source_time_s": {t}}}"#);
    inbox.file(InputTopic::PanTemperature, "k", pan(10.0).as_bytes());
    inbox.file(InputTopic::PanTemperature, "k", pan(5.0).as_bytes());
    assert_eq!(inbox.rejections.len(), 1, "time going back is refused");
    inbox.file(InputTopic::Event, "k", br#"{"event": "reset", "source_time_s": 0.0}"#);
    inbox.file(InputTopic::PanTemperature, "k", pan(5.0).as_bytes());
    assert_eq!(inbox.rejections.len(), 1, "after a reset it is accepted");
    assert_eq!(inbox.inputs.len(), 3);
}

/// Goal: with `forecast_engine = "column"` every published forecast carries the column's last
/// comparison with the fork; a column forecast is published only while that comparison agreed,
/// and no forecast's comparison is older than `forecast_check_every` forecasts.
#[test]
fn the_column_engine_publishes_its_check_with_every_forecast() {
    // The shipped mesh: on a coarser one the column and the fork disagree by 4 % (the fallback's case).
    let mut scene = crate::scene::Scene::load(concat!(env!("CARGO_MANIFEST_DIR"), "/twin-config/gel-f2.toml")).unwrap();
    scene.doneness.forecast_engine = ForecastEngine::Column;
    scene.doneness.forecast_lag_s = 0.0;
    // One every 5 s however costly (a check costs both engines' work).
    scene.doneness.forecast_newton_per_interval = usize::MAX;
    let every = scene.doneness.forecast_check_every;
    let context = DriverContext {
        scenes: Arc::new(BTreeMap::from([("gel-f2".to_string(), scene)])),
        default_scene: "gel-f2".into(),
        input: InputChoice::Auto,
        step_s: 1.0,
        models: Default::default(),
        forecast_interval_s: Some(5.0),
        forecasts: None,
        late_forecasts: LateForecasts::Wait,
    };
    let pan = |t: f64| HobInput::Pan {
        temperature_c: 137.0,
        source_time_s: t,
    };
    let placed = HobInput::Event(crate::live::payload::Event {
        event: crate::live::payload::EventKind::Placed,
        scene: None,
        source_time_s: 0.0,
    });
    let mut driver = HobDriver::new("gel-f2");
    driver.apply(vec![pan(0.0), placed], &context);
    let mut published: Vec<Forecast> = Vec::new();
    for k in 1..=80 {
        let steps = driver.apply(vec![pan(k as f64)], &context);
        let f = steps.last().and_then(|s| s.doneness).and_then(|d| d.forecast);
        if let Some(f) = f.filter(|f| published.last().is_none_or(|p| p.made_at_s != f.made_at_s)) {
            published.push(f);
        }
    }
    assert!(published.len() > every, "{} forecasts", published.len());
    let mut since_check = 0;
    for f in &published {
        let check = f.check.unwrap_or_else(|| panic!("a forecast without its check: {f:?}"));
        assert!(check.made_at_s <= f.made_at_s + 1e-9);
        if f.engine == ForecastEngine::Column {
            assert!(
                check.agrees,
                "a column forecast published after a disagreement: {check:?}"
            );
        }
        since_check = if check.made_at_s == f.made_at_s {
            0
        } else {
            since_check + 1
        };
        assert!(since_check < every, "a check {since_check} forecasts old");
    }
    assert!(
        published.iter().any(|f| f.engine == ForecastEngine::Column),
        "the gel's column agrees with the fork at F2 (docs/performance.md), so some are the column's: {:?}",
        published.iter().map(|f| f.check).collect::<Vec<_>>()
    );
}

/// A context of `scene` alone (as burger-f2), 1 s steps, no forecasts.
fn burger_context(scene: crate::scene::Scene) -> DriverContext {
    DriverContext::offline(BTreeMap::from([("burger-f2".to_string(), scene)]), "burger-f2")
}

/// The messages of an emulated cook of `scene` with a probe and a top-surface thermometer, turned
/// over at `flip_at_s` (s after placement): (key, payload) in order.
fn emulated_cook(scene: &crate::scene::Scene, flip_at_s: Vec<f64>) -> Vec<(String, Vec<u8>)> {
    use crate::live::emulator::{EmulatorConfig, HobEmulator};
    let config = EmulatorConfig {
        vary: Some(3),
        probe: true,
        top_ir: true,
        flip_at_s,
        noise_k: 0.2,
        seed: 0x2545_F491_4F6C_DD1D,
        ..EmulatorConfig::new(scene.clone(), "h1")
    };
    let mut hob = HobEmulator::new(&config).unwrap();
    let mut out = Vec::new();
    while let Some(messages) = hob.sample().unwrap() {
        for m in messages {
            out.push((m.topic.key("", "h1"), m.payload));
        }
        hob.advance(config.sample_interval_s).unwrap();
    }
    out
}

/// Goal: a scene with `[estimation] enabled` gets the estimator in the driver: the probe's and
/// the top thermometer's readings are taken (one per observation while on the pan, none refused),
/// the steps carry an estimate once fitted, and the status says it runs; a
/// turn does not stop it (the members turn with the product), nor does the removal (they rest
/// with it, and the status says so); a hob first heard mid-preheat gets none, and the status says
/// why.
#[test]
fn the_driver_estimates_the_product_where_the_scene_asks() {
    let mut scene =
        crate::scene::Scene::load(concat!(env!("CARGO_MANIFEST_DIR"), "/twin-config/burger-f2.toml")).unwrap();
    scene.duration_s = 90.0;
    scene.estimation.as_mut().unwrap().enabled = true;
    let messages = emulated_cook(&scene, vec![45.0]);
    let context = burger_context(scene.clone());
    let follow = |skip: usize| {
        let mut inbox = HobInbox::default();
        let mut driver = HobDriver::new("burger-f2");
        let (mut estimated, mut statuses) = (Vec::new(), Vec::<String>::new());
        for (key, bytes) in messages.iter().skip(skip).filter(|(k, _)| k.starts_with("hob/")) {
            let (_, topic) = InputTopic::parse_key("", key).expect("a hob key");
            inbox.file(topic, key, bytes);
            let arrived = inbox.take();
            assert_eq!(arrived.rejected, 0, "{:?}", arrived.rejections);
            for step in driver.apply(arrived.inputs, &context) {
                estimated.extend(step.estimate);
            }
            if let Some(status) = driver.estimation_status() {
                if statuses.last() != Some(&status)
                    && !(status.starts_with("running") && statuses.last().is_some_and(|s| s.starts_with("running")))
                {
                    statuses.push(status);
                }
            }
        }
        (estimated, statuses, driver.rejected)
    };
    let (estimated, statuses, rejected) = follow(0);
    assert_eq!(rejected, 0);
    let last = estimated.last().expect("estimates on the steps");
    assert!(
        last.fits >= 2 && last.core_low_c < last.core_c && last.core_c < last.core_high_c,
        "{last:?}"
    );
    assert!(last.forecast_made_at_s.is_some(), "a forecast after the fits: {last:?}");
    assert_eq!(last.parameters.len(), 5);
    // 90 s on the pan, an observation every 10 s.
    assert!(
        (8..=9).contains(&last.probe_readings) && last.top_readings == last.probe_readings,
        "{last:?}"
    );
    assert_eq!((last.refused_probe_readings, last.refused_top_readings), (0, 0));
    let after_turn = estimated.iter().filter(|e| e.time_s > 45.0);
    assert!(
        after_turn.count() >= 40 && last.time_s >= 89.0,
        "estimated to {} s",
        last.time_s
    );
    assert!(statuses[0].starts_with("running"), "{statuses:?}");
    assert!(
        statuses.last().is_some_and(|s| s.starts_with("resting")),
        "off the pan the members rest: {statuses:?}"
    );
    // From the middle of the preheat: the estimator's reference pan cannot start there.
    let (estimated, statuses, _) = follow(messages.len() / 8);
    assert!(estimated.is_empty());
    assert!(statuses.len() == 1 && statuses[0].contains("switch-on"), "{statuses:?}");
}

/// Goal: a `placed` event naming a path (`../../etc/passwd`, an absolute one) is refused with a
/// reason the status carries, and no twin starts; the scene is looked up only among those loaded
/// from the scene directory.
#[test]
fn a_placed_event_naming_a_path_is_refused() {
    let scene = crate::scene::Scene::load(concat!(env!("CARGO_MANIFEST_DIR"), "/twin-config/burger-f2.toml")).unwrap();
    let context = burger_context(scene);
    for (k, named) in ["../../etc/passwd", "/etc/passwd", "..", "burger-f2/../../x"]
        .into_iter()
        .enumerate()
    {
        let mut driver = HobDriver::new("burger-f2");
        let placed = HobInput::Event(crate::live::payload::Event {
            event: crate::live::payload::EventKind::Placed,
            scene: Some(named.into()),
            source_time_s: 0.0,
        });
        let steps = driver.apply(
            vec![
                HobInput::Pan {
                    temperature_c: 140.0,
                    source_time_s: 0.0,
                },
                placed,
            ],
            &context,
        );
        assert!(steps.is_empty() && driver.twin().is_none(), "{named}: no twin");
        assert_eq!(driver.rejected, 1, "{named} ({k})");
        let reason = driver.last_rejection.clone().unwrap();
        assert!(
            reason.contains(named) && reason.contains("looks like a path"),
            "{reason}"
        );
    }
}
