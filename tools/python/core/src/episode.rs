//! One episode of the car: the road of a seed, emsus-car's model stepped by four currents, the
//! passive car's tyre load and deflection RMS on the same road (the reward's scale), and the
//! reward's terms. Used by `Car` (one environment) and `Cars` (a vector of them).

use emsus_car::Source;
use emsus_types::LoadedScenario;
use emsus_types::columns::COLUMNS;

/// The index in [`COLUMNS`] of the column named `name`.
fn column(name: &str) -> usize {
    COLUMNS.iter().position(|c| c.name == name).unwrap_or(0)
}

/// What the reward reads each step: heave, pitch and roll acceleration, each corner's tyre load
/// and deflection.
#[derive(Clone, Copy)]
pub(crate) struct Reads {
    heave: usize,
    pitch: usize,
    roll: usize,
    tyre: usize,
    deflection: usize,
}

impl Reads {
    pub(crate) fn new() -> Self {
        Self {
            heave: column("heave_acc"),
            pitch: column("pitch_acc"),
            roll: column("roll_acc"),
            tyre: column("tyre"),
            deflection: column("defl"),
        }
    }
}

/// Why a call on an episode is refused.
pub(crate) enum Refused {
    /// The scenario cannot be built (bad input).
    Scenario(String),
    /// Not now (before reset, after the end).
    State(String),
    /// A bad action.
    Action(String),
}

/// One step's outcome: the observation, the reward, its five terms, whether the episode ended.
pub(crate) type Outcome = ([f64; 16], f64, [f64; 5], bool);

/// An episode under way.
pub(crate) struct Episode {
    pub(crate) car: emsus_car::Car,
    passive: [[f64; 4]; 2],
}

/// The scenario of `loaded` on the road of `seed`, and that road.
fn road(
    loaded: &LoadedScenario,
    seed: u64,
) -> Result<(LoadedScenario, std::sync::Arc<emsus_road::Road>), Refused> {
    let mut l = loaded.clone();
    l.scenario.seed = seed;
    let profile = emsus_run::input::profile(&l).map_err(|e| Refused::Scenario(e.to_string()))?;
    let road = emsus_car::Car::road(&l.scenario, profile)
        .map_err(|e| Refused::Scenario(format!("error: {e}")))?;
    Ok((l, std::sync::Arc::new(road)))
}

fn car(
    l: &LoadedScenario,
    road: std::sync::Arc<emsus_road::Road>,
) -> Result<emsus_car::Car, Refused> {
    emsus_car::Car::on_road(&l.scenario, road, false)
        .map_err(|e| Refused::Scenario(format!("error: {e}")))
}

/// What every episode on the road of one seed starts from: the scenario with that seed, its road,
/// and the passive car's tyre load and deflection RMS on it. Built once a seed (most of a reset's
/// cost is the road's synthesis), kept by [`Roads`].
pub(crate) struct Prepared {
    loaded: LoadedScenario,
    road: std::sync::Arc<emsus_road::Road>,
    passive: [[f64; 4]; 2],
}

impl Prepared {
    pub(crate) fn new(loaded: &LoadedScenario, reads: Reads, seed: u64) -> Result<Self, Refused> {
        let (loaded, road) = road(loaded, seed)?;
        let mut passive = car(&loaded, road.clone())?;
        let (mut sums, mut n) = ([[0.0f64; 4]; 2], 0.0f64);
        for _ in 0..passive.steps() {
            passive.step();
            let [tyre, deflection] = &mut sums;
            for (c, (t2, d2)) in tyre.iter_mut().zip(deflection.iter_mut()).enumerate() {
                let at = |column| passive.output(Source::Column { column, corner: c });
                *t2 += at(reads.tyre).powi(2);
                *d2 += at(reads.deflection).powi(2);
            }
            n += 1.0;
        }
        let passive = sums.map(|q| q.map(|s| (s / n.max(1.0)).sqrt().max(1e-12)));
        Ok(Self {
            loaded,
            road,
            passive,
        })
    }
}

/// The roads of the seeds met last, at most [`Roads::KEEP`], so that episodes on seeds seen
/// before (training on a fixed set) start without synthesising their road again.
#[derive(Default)]
pub(crate) struct Roads {
    kept: std::collections::HashMap<u64, std::sync::Arc<Prepared>>,
    order: std::collections::VecDeque<u64>,
}

impl Roads {
    const KEEP: usize = 64;

    /// The prepared road of `seed` if it is kept.
    pub(crate) fn kept(&self, seed: u64) -> Option<std::sync::Arc<Prepared>> {
        self.kept.get(&seed).cloned()
    }

    /// Keeps the prepared road of `seed`, forgetting the oldest beyond [`Roads::KEEP`].
    pub(crate) fn keep(&mut self, seed: u64, p: std::sync::Arc<Prepared>) {
        if self.kept.insert(seed, p).is_none() {
            self.order.push_back(seed);
        }
        while self.order.len() > Self::KEEP {
            if let Some(old) = self.order.pop_front() {
                self.kept.remove(&old);
            }
        }
    }
}

impl Episode {
    /// An episode on a prepared road, the car at rest.
    pub(crate) fn new(p: &Prepared) -> Result<Self, Refused> {
        Ok(Self {
            car: car(&p.loaded, p.road.clone())?,
            passive: p.passive,
        })
    }

    /// The measurements each corner controller gets (FL FR RL RR; body acceleration, body
    /// velocity, deflection, deflection rate).
    pub(crate) fn observation(&self) -> [f64; 16] {
        std::array::from_fn(|i| {
            self.car.output(Source::Measurement {
                quantity: i % 4,
                corner: i / 4,
            })
        })
    }

    /// Whether the episode has ended.
    pub(crate) fn ended(&self) -> bool {
        self.car.step_index() >= self.car.steps()
    }

    /// Holds `action` (four currents, A) for `steps` steps.
    pub(crate) fn step(
        &mut self,
        reads: Reads,
        weights: &[f64; 5],
        action: [f64; 4],
        steps: u64,
    ) -> Result<Outcome, Refused> {
        if self.ended() {
            return Err(Refused::State(
                "the episode has ended: call reset() before stepping again".into(),
            ));
        }
        if let Some(a) = action.iter().find(|a| !a.is_finite()) {
            return Err(Refused::Action(format!(
                "the action must be four finite currents (A), got {a}"
            )));
        }
        let (car, passive) = (&mut self.car, &self.passive);
        for (corner, a) in action.iter().enumerate() {
            car.set_command(corner, *a);
        }
        let mut terms = [0.0; 5];
        let mut n = 0.0;
        for _ in 0..steps.max(1) {
            if car.step_index() >= car.steps() {
                break;
            }
            car.step();
            n += 1.0;
            let at = |column| car.output(Source::Column { column, corner: 0 });
            terms[0] += at(reads.heave).powi(2);
            terms[1] += at(reads.pitch).powi(2);
            terms[2] += at(reads.roll).powi(2);
            for (c, (t_rms, d_rms)) in passive[0].iter().zip(&passive[1]).enumerate() {
                let at = |column| car.output(Source::Column { column, corner: c });
                let (t, d) = (at(reads.tyre) / t_rms, at(reads.deflection) / d_rms);
                terms[3] += (t * t - 1.0).max(0.0) / 4.0;
                terms[4] += (d * d - 1.0).max(0.0) / 4.0;
            }
        }
        let terms = terms.map(|t| t / f64::max(n, 1.0));
        let reward = -terms.iter().zip(weights).map(|(t, w)| t * w).sum::<f64>();
        Ok((self.observation(), reward, terms, self.ended()))
    }
}
