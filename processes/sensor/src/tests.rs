use super::*;

/// A scenario of `duration_s` on a road of `road` (a `[road]` table) with `sensor` (a `[sensor]`
/// table's lines) and `faults` (`[[fault]]` tables).
fn scenario(duration_s: f64, road: &str, sensor: &str, faults: &str) -> Scenario {
    let text = format!(
        "name = \"t\"\nduration_s = {duration_s}\nspeed_kmh = 20.0\nseed = 7\n[road]\n{road}\n\
         [controller]\nkind = \"lqr-preview\"\npreview_source = \"sensor\"\n[sensor]\n{sensor}\n{faults}"
    );
    emsus_types::parse_scenario(std::path::Path::new("t.toml"), &text, &[])
        .expect("a valid scenario")
        .scenario
}

fn road_of(s: &Scenario) -> Road {
    Road::of_scenario(s, None, &mut |_| {}).expect("a road")
}

/// Every sample of a run.
fn samples(s: &Scenario, road: &Road) -> Vec<LookAhead> {
    let mut task = SensorTask::new(s, road, 1);
    (0..=s.steps()).filter_map(|k| task.step(k)).collect()
}

#[test]
fn a_perfect_sensor_sees_the_road_ahead_as_it_was_when_the_frame_was_taken() {
    let s = scenario(
        2.0,
        "kind = \"sine\"\namplitude_m = 0.01\nwavelength_m = 3.0",
        "noise_m = 0.0\nbias_drift_m_per_sqrt_s = 0.0\ndropout = 0.0\nlatency_steps = 40",
        "",
    );
    let road = road_of(&s);
    let all = samples(&s, &road);
    let p = s.sensor();
    // A frame every 33 steps (30 Hz), each 40 steps after its capture.
    assert_eq!(p.frame_steps(s.dt_s), 33);
    assert!(
        all.iter()
            .all(|x| x.frame == LookAhead::FRAME && x.step as i64 == x.frame_step + 40)
    );
    assert_eq!(all.len(), ((s.steps() - 40) / 33 + 1) as usize);
    // Before its first sample, the frames it took before the run (the car was driving): a frame
    // every 33 steps up to the newest arrived by step 0, from the one whose near point was behind
    // the rear wheel's start on.
    let before = SensorTask::new(&s, &road, 1).before_run();
    let wheelbase = s.vehicle.wheelbase_m();
    assert!(
        before
            .iter()
            .all(|x| x.frame == LookAhead::BEFORE && x.step == 0)
    );
    assert!(
        before
            .windows(2)
            .all(|w| w[1].frame_step == w[0].frame_step + 33)
    );
    let last = before.last().expect("frames before the run").frame_step;
    assert!((-33 - 40..=-40).contains(&last), "{last}");
    let first = before[0].frame_step as f64 * s.dt_s * s.speed_m_per_s();
    assert!(first + p.near_m < -wheelbase, "{first}");
    assert!(first + p.near_m > -wheelbase - 2.0 * 33.0 * s.dt_s * s.speed_m_per_s());
    for x in before.iter().chain(&all) {
        let t = x.frame_step as f64 * s.dt_s;
        for (track, corner) in TRACKS.iter().enumerate() {
            for (i, h) in x.track_m(track).iter().enumerate() {
                let truth = road.height_ahead_m(*corner, t, p.distance_m(i));
                assert!((h - truth).abs() < 1e-12, "{h} against {truth}");
            }
        }
    }
}

#[test]
fn noise_grows_with_distance_and_is_the_seeds() {
    let flat = "kind = \"flat\"";
    let sensor = "noise_m = 0.004\nbias_drift_m_per_sqrt_s = 0.0\ndropout = 0.0";
    let s = scenario(60.0, flat, sensor, "");
    let road = road_of(&s);
    let all = samples(&s, &road);
    let p = s.sensor();
    let n = p.points();
    let sd = |i: usize| {
        let xs: Vec<f64> = all
            .iter()
            .flat_map(|x| [x.heights_m[0][i], x.heights_m[1][i]])
            .collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        assert!(mean.abs() < 3e-4, "mean {mean}");
        (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64).sqrt()
    };
    // 3600 samples of each point: its standard deviation within 5 %.
    let (near, far) = (sd(0), sd(n - 1));
    assert!((far / 0.004 - 1.0).abs() < 0.05, "{far}");
    assert!(
        (near / (0.004 * p.near_m / p.far_m) - 1.0).abs() < 0.05,
        "{near}"
    );
    // The same seed gives the same frames; another, others.
    assert_eq!(samples(&s, &road), all);
    let mut other = s.clone();
    other.seed = 8;
    assert_ne!(samples(&other, &road)[0].heights_m, all[0].heights_m);
}

#[test]
fn frames_are_lost_in_bursts_at_the_models_rate() {
    let sensor = "noise_m = 0.0\ndropout = 0.2\ndropout_burst_frames = 4.0";
    let s = scenario(600.0, "kind = \"flat\"", sensor, "");
    let road = road_of(&s);
    let all = samples(&s, &road);
    let lost = all.iter().filter(|x| x.frame == 0).count() as f64;
    let fraction = lost / all.len() as f64;
    assert!((fraction - 0.2).abs() < 0.02, "{fraction} of {}", all.len());
    let bursts = all
        .windows(2)
        .filter(|w| w[0].frame == 1 && w[1].frame == 0)
        .count() as f64;
    let mean_burst = lost / bursts;
    assert!((mean_burst / 4.0 - 1.0).abs() < 0.1, "{mean_burst}");
}

#[test]
fn faults_lose_freeze_and_blur_frames_over_their_stretch() {
    let sine = "kind = \"sine\"\namplitude_m = 0.01\nwavelength_m = 3.0";
    let clean = "noise_m = 0.0\nbias_drift_m_per_sqrt_s = 0.0\ndropout = 0.0\nlatency_steps = 0";
    let fault = |kind: &str| {
        format!("[[fault]]\nat_s = 1.0\nuntil_s = 2.0\ntarget = \"sensor\"\nkind = \"{kind}\"")
    };
    let during = |x: &LookAhead| (1000..2000).contains(&x.frame_step);
    for kind in ["lost", "blind"] {
        let s = scenario(3.0, sine, clean, &fault(kind));
        let all = samples(&s, &road_of(&s));
        assert!(all.iter().all(|x| (x.frame == 0) == during(x)), "{kind}");
    }
    let s = scenario(3.0, sine, clean, &fault("frozen"));
    let all = samples(&s, &road_of(&s));
    let last_before = all
        .iter()
        .rfind(|x| x.frame_step < 1000)
        .expect("a frame before");
    for x in all.iter().filter(|x| during(x)) {
        assert_eq!(x.frame, 1);
        assert_eq!(
            x.heights_m, last_before.heights_m,
            "frozen at step {}",
            x.step
        );
    }
    assert!(
        all.iter()
            .filter(|x| x.frame_step >= 2000)
            .all(|x| x.heights_m != last_before.heights_m)
    );
    let s = scenario(
        3.0,
        sine,
        clean,
        &format!("{}\nnoise_m = 0.02", fault("noisy")),
    );
    let road = road_of(&s);
    let p = s.sensor();
    for x in samples(&s, &road) {
        let t = x.frame_step as f64 * s.dt_s;
        let err: f64 = x
            .track_m(0)
            .iter()
            .enumerate()
            .map(|(i, h)| (h - road.height_ahead_m(Corner::FrontLeft, t, p.distance_m(i))).powi(2))
            .sum::<f64>()
            / p.points() as f64;
        assert_eq!(
            err.sqrt() > 0.01,
            during(&x),
            "step {}: {}",
            x.step,
            err.sqrt()
        );
    }
}
