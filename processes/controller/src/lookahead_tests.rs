use super::*;
use crate::lqr::{test_model, uniform};

const SPEED: f64 = 5.56;

/// A road of a few sines (m) at distance `s_m`.
fn road(s_m: f64) -> f64 {
    use emsus_math::sin;
    let tau = 2.0 * std::f64::consts::PI;
    0.01 * sin(tau * s_m / 3.0) + 0.004 * sin(tau * s_m / 1.3 + 1.0)
}

/// About a standard normal number.
fn normal(state: &mut u64) -> f64 {
    (0..12).map(|_| uniform(state) + 0.5).sum::<f64>() - 6.0
}

/// The frame of the front-left track captured at step `c` (the front wheel at v dt c), with
/// `noise` times the sensor's noise and the heights of `frozen` if given.
fn frame(p: &SensorParams, c: u64, k: u64, noise: f64, rng: &mut u64) -> LookAhead {
    let mut s = LookAhead {
        step: k,
        frame_step: c as i64,
        frame: 1,
        points: p.points() as u32,
        near_m: p.near_m,
        spacing_m: p.spacing_m,
        ..LookAhead::default()
    };
    for i in 0..p.points() {
        let d = p.distance_m(i);
        let x = SPEED * 0.001 * c as f64 + d;
        // The right track the left one 1.5 m later: the axle's road is their mean.
        s.heights_m[0][i] = road(x) + noise * p.noise_at_m(d) * normal(rng);
        s.heights_m[1][i] = road(x + 1.5) + noise * p.noise_at_m(d) * normal(rng);
    }
    s
}

fn preview(p: &SensorParams) -> SensorPreview {
    let m = test_model();
    SensorPreview::new(&m, &Weights::of(&Default::default()), p, 0, 0.0, SPEED).expect("designed")
}

/// Runs a preview over `steps`, a frame every 33 steps 40 steps after its capture made by
/// `make(capture, arrival)` (none: lost); returns each step's feed-forward.
fn run(
    la: &mut SensorPreview,
    steps: u64,
    mut make: impl FnMut(u64, u64) -> Option<LookAhead>,
) -> Vec<Option<(f64, f64)>> {
    (0..steps)
        .map(|k| {
            if k >= 40 && (k - 40) % 33 == 0 {
                let sample = make(k - 40, k);
                la.receive(k, sample.as_ref());
            }
            la.at(k)
        })
        .collect()
}

#[test]
fn a_perfect_sensor_gives_the_feed_forward_of_the_true_road_under_the_axle() {
    let p = SensorParams {
        noise_m: 0.0,
        ..SensorParams::default()
    };
    let mut la = preview(&p);
    let mut rng = 1;
    let out = run(&mut la, 3000, |c, k| Some(frame(&p, c, k, 0.0, &mut rng)));
    // Off until the profile reaches from the wheel to the near limit (seen 40 steps after the
    // first frame was taken at 0: the near limit's 810 steps), then on.
    let first = out.iter().position(Option::is_some).expect("on");
    assert!((800..900).contains(&first), "{first}");
    assert!(out[first..].iter().all(Option::is_some));
    // The feed-forward over the true road's velocities under the axle (the mean of its two
    // tracks: the road the heave meets), as far as the profile reaches.
    let (gains, dt) = (&la.gains, 0.001);
    let at = |n: u64| {
        let x = SPEED * dt * n as f64;
        0.5 * (road(x) + road(x + 1.5))
    };
    let mut worst: f64 = 0.0;
    let mut scale: f64 = 0.0;
    for k in (1500..3000u64).step_by(50) {
        // The newest frame, taken at k - 40 - (k - 40) % 33, reaches 15 m from where it was.
        let reach = (p.far_m * la.steps_per_m) as u64 - (k - 40) % 33 - 40;
        let truth: f64 = gains
            .iter()
            .take(reach as usize)
            .enumerate()
            .map(|(j, g)| g * (at(k + j as u64 + 1) - at(k + j as u64)) / dt)
            .sum();
        let (_, feed) = out[k as usize].expect("on");
        worst = worst.max((feed - truth).abs());
        scale = scale.max(truth.abs());
    }
    assert!(worst < 0.02 * scale, "{worst} of {scale}");
}

#[test]
fn a_gap_in_the_frames_turns_it_off_once_the_profile_ends_and_it_comes_back() {
    let p = SensorParams::default();
    let mut la = preview(&p);
    let mut rng = 2;
    // Frames lost from capture step 1000 to 3500: the profile seen up to then reaches 15 m
    // (2698 steps) ahead of the wheel at 1000, so it ends short of the near limit at about
    // 1000 + 2698 - 810.
    let out = run(&mut la, 6000, |c, k| {
        (!(1000..3500).contains(&c)).then(|| frame(&p, c, k, 1.0, &mut rng))
    });
    let r = la.report().clone();
    assert_eq!(r.rejected, 0, "{r:?}");
    assert_eq!(r.fallbacks.len(), 1, "{r:?}");
    let (off, on) = r.fallbacks[0];
    assert!((2800..2960).contains(&off), "{off}");
    // Back once frames from 3500 on reach from the wheel to the near limit again.
    let on = on.expect("back");
    assert!((3500 + 800..3500 + 900).contains(&on), "{on}");
    assert!(out[off as usize..on as usize].iter().all(Option::is_none));
    assert_eq!(r.with + r.without, 6000);
}

#[test]
fn the_check_takes_the_models_noise_and_rejects_a_frozen_or_a_noisier_sensor() {
    let p = SensorParams::default();
    let mut rng = 3;
    let mut la = preview(&p);
    run(&mut la, 12_000, |c, k| Some(frame(&p, c, k, 1.0, &mut rng)));
    assert_eq!(la.report().rejected, 0, "the model's own noise");
    // Frozen from capture step 2000: the frame before, again and again.
    let mut la = preview(&p);
    let mut last = None;
    run(&mut la, 6000, |c, k| {
        let f = match (&last, c >= 2000) {
            (Some(l), true) => LookAhead {
                step: k,
                frame_step: c as i64,
                ..*l
            },
            _ => frame(&p, c, k, 1.0, &mut rng),
        };
        last = Some(f);
        Some(f)
    });
    let frozen = (6000 - 40 - 2000) / 33;
    assert!(
        la.report().rejected.abs_diff(frozen) <= 1,
        "{:?}",
        la.report()
    );
    // Five times the model's noise.
    let mut la = preview(&p);
    run(&mut la, 6000, |c, k| {
        Some(frame(&p, c, k, if c >= 2000 { 5.0 } else { 1.0 }, &mut rng))
    });
    assert!(
        la.report().rejected.abs_diff(frozen) <= 1,
        "{:?}",
        la.report()
    );
}
