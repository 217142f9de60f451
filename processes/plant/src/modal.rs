//! Undamped natural modes of the linearised car (tyres in contact, dampers removed), an
//! independent check of the parameters against the paper's vehicle: heave about 1.60 Hz,
//! pitch 1.79 Hz, roll 2.15 Hz, wheel hop 12.1 Hz.

use emsus_types::scenario::VehicleParams;
use nalgebra::{DMatrix, SymmetricEigen};

/// Which coordinate dominates a mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModeShape {
    /// Body heave.
    Heave,
    /// Body pitch.
    Pitch,
    /// Body roll.
    Roll,
    /// Wheels bouncing on their tyres (left and right wheels of an axle hop together, in phase or
    /// in anti-phase, so no single corner owns a mode).
    WheelHop,
}

/// One undamped mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mode {
    /// Natural frequency (Hz).
    pub frequency_hz: f64,
    /// The coordinate with the largest share of the mode's kinetic energy.
    pub shape: ModeShape,
}

/// The seven undamped modes, lowest frequency first.
pub fn natural_modes(p: &VehicleParams) -> Vec<Mode> {
    let (a, b) = (p.cg_to_front_m, p.cg_to_rear_m);
    let (tf, tr) = (p.half_track_front_m, p.half_track_rear_m);
    let pitch_lever = [-a, -a, b, b];
    let roll_lever = [tf, -tf, tr, -tr];
    let mut mass = vec![p.body_mass_kg, p.pitch_inertia_kg_m2, p.roll_inertia_kg_m2];
    mass.extend_from_slice(&p.wheel_mass_kg);
    let mut k = DMatrix::<f64>::zeros(7, 7);
    for i in 0..4 {
        // Spring stretch = x_w - (x_b + lp theta + lr phi): gradient g over the seven coordinates.
        let mut g = nalgebra::DVector::<f64>::zeros(7);
        g[0] = -1.0;
        g[1] = -pitch_lever[i];
        g[2] = -roll_lever[i];
        g[3 + i] = 1.0;
        k += p.spring_n_per_m[i] * &g * g.transpose();
        k[(3 + i, 3 + i)] += p.tyre_n_per_m[i];
    }
    let scaled = DMatrix::from_fn(7, 7, |r, c| k[(r, c)] / (mass[r] * mass[c]).sqrt());
    let eig = SymmetricEigen::new(scaled);
    let mut modes: Vec<Mode> = (0..7)
        .map(|m| {
            let v = eig.eigenvectors.column(m);
            // Mass-normalised coordinates: v_i^2 is the share of kinetic energy.
            let dominant = (0..7)
                .max_by(|&x, &y| v[x].powi(2).total_cmp(&v[y].powi(2)))
                .unwrap_or(0);
            let shape = match dominant {
                0 => ModeShape::Heave,
                1 => ModeShape::Pitch,
                2 => ModeShape::Roll,
                _ => ModeShape::WheelHop,
            };
            Mode {
                frequency_hz: eig.eigenvalues[m].max(0.0).sqrt() / (2.0 * std::f64::consts::PI),
                shape,
            }
        })
        .collect();
    modes.sort_by(|x, y| x.frequency_hz.total_cmp(&y.frequency_hz));
    modes
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frequency(modes: &[Mode], shape: ModeShape) -> f64 {
        modes
            .iter()
            .find(|m| m.shape == shape)
            .map(|m| m.frequency_hz)
            .unwrap_or_else(|| panic!("no {shape:?} mode in {modes:?}"))
    }

    fn within(x: f64, want: f64, rel: f64) -> bool {
        ((x - want) / want).abs() <= rel
    }

    #[test]
    fn natural_frequencies_match_the_independent_check() {
        let modes = natural_modes(&VehicleParams::default());
        let heave = frequency(&modes, ModeShape::Heave);
        let pitch = frequency(&modes, ModeShape::Pitch);
        let roll = frequency(&modes, ModeShape::Roll);
        assert!(within(heave, 1.60, 0.02), "heave {heave} Hz");
        assert!(within(pitch, 1.79, 0.02), "pitch {pitch} Hz");
        assert!(within(roll, 2.15, 0.02), "roll {roll} Hz");
        let hops: Vec<f64> = modes
            .iter()
            .filter(|m| m.shape == ModeShape::WheelHop)
            .map(|m| m.frequency_hz)
            .collect();
        assert_eq!(hops.len(), 4, "{modes:?}");
        for hop in hops {
            assert!(within(hop, 12.1, 0.02), "wheel hop {hop} Hz");
        }
    }
}
