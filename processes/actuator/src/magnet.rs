//! The magnet assembly's field: the paper's 2-D surface-current (Ampere molecular current) model,
//! Eq. 1-6, for the two layers of six radially magnetised rings.
//!
//! How the paper's symbols are read (its figures do not say; these are project choices):
//! - x is the axial coordinate, from the centre of the first ring; y is radial, measured from the
//!   radial centre line of a ring layer. Ring j (j = 1..6) spans x in (j-1)(h+s) +- h/2.
//! - h = 12.5 mm is the ring's axial length (Table 4 `H_m`), s = 3 mm the heat-dissipating ring
//!   between two magnet rings (`H_hd`), so the pitch h + s is 15.5 mm and the six rings span
//!   exactly the 90 mm the paper plots.
//! - l is the ring's radial wall thickness, (OD - ID) / 2 = 6 mm for both layers (Table 4; Table
//!   1's "radial length" of 10-12 mm is the difference of diameters, twice this).
//! - A ring magnetised along y is two current sheets on its axial faces, k_v = B_r / mu_0, of
//!   opposite sense; Eq. 5 and 6 are their B_y. Summed over the six rings of a layer (Eq. 4).
//! - Both layers are magnetised outward (the small rings' N pole and the large rings' S pole face
//!   the gap), so in the gap both add: B_y = B_y1 + B_y2.
//! - Evaluated at one radius, by default the middle of the air gap between the small rings' outer
//!   face (r = 26.3 mm) and the large rings' inner face (r = 32.3 mm): r = 29.3 mm, which is
//!   6 mm from the radial centre line of each layer (r = 23.3 mm and 35.3 mm).
//!
//! The model is magnets in air: no soft iron (the heat-dissipating rings, about 1.9 T in the paper's
//! FEM, and the yoke concentrate the flux in the gap and flatten it), no curvature (a 2-D sheet,
//! not a ring), no demagnetisation. Between two rings of the same polarity the sheets' return
//! flux makes B_y dip, below zero at mid-gap.

use std::f64::consts::PI;

/// Table 4's geometry and the magnets' remanence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagnetArray {
    /// Remanence B_r (T); the paper gives 1.38-1.44.
    pub remanence_t: f64,
    /// Axial length of a magnet ring, h (m).
    pub ring_height_m: f64,
    /// Axial length of the heat-dissipating ring between two magnet rings, s (m).
    pub spacer_m: f64,
    /// Rings per layer.
    pub rings: usize,
    /// Radial centre line and wall thickness of the small (inner) rings (m).
    pub small: (f64, f64),
    /// Radial centre line and wall thickness of the large (outer) rings (m).
    pub large: (f64, f64),
    /// Radius at which B_y is evaluated (m).
    pub radius_m: f64,
}

impl Default for MagnetArray {
    /// The paper's actuator (Table 4), B_r = 1.41 T (the middle of 1.38-1.44), at mid-gap.
    fn default() -> Self {
        let ring =
            |od_mm: f64, id_mm: f64| ((od_mm + id_mm) / 4.0 * 1e-3, (od_mm - id_mm) / 2.0 * 1e-3);
        Self {
            remanence_t: 1.41,
            ring_height_m: 12.5e-3,
            spacer_m: 3.0e-3,
            rings: 6,
            small: ring(52.6, 40.6),
            large: ring(76.6, 64.6),
            radius_m: Self::GAP_MIDDLE_M,
        }
    }
}

impl MagnetArray {
    /// The middle of the air gap between the two layers (m): (26.3 + 32.3) / 2 mm.
    pub const GAP_MIDDLE_M: f64 = 29.3e-3;

    /// The ring pitch h + s (m).
    pub fn pitch_m(&self) -> f64 {
        self.ring_height_m + self.spacer_m
    }

    /// Axial centre of ring `j` (0-based) (m).
    pub fn ring_centre_m(&self, j: usize) -> f64 {
        j as f64 * self.pitch_m()
    }

    /// The axial extent of the rings (m): the paper's 90 mm.
    pub fn span_m(&self) -> (f64, f64) {
        let h2 = self.ring_height_m / 2.0;
        (-h2, self.ring_centre_m(self.rings - 1) + h2)
    }

    /// B_y of one layer (Eq. 4-6) at axial position `x` and radial distance `y` from the layer's
    /// centre line, for rings of wall thickness `l` (SI units).
    fn layer_t(&self, x: f64, y: f64, l: f64) -> f64 {
        let h2 = self.ring_height_m / 2.0;
        // arctan(num / den) as the paper writes it; on a sheet's plane (den = 0) its limit.
        let at = |num: f64, den: f64| {
            if den == 0.0 {
                (PI / 2.0).copysign(num)
            } else {
                emsus_math::atan(num / den)
            }
        };
        let k = self.remanence_t / (2.0 * PI); // mu_0 k_v / (2 pi) with k_v = B_r / mu_0
        (0..self.rings)
            .map(|j| {
                let a = x - self.ring_centre_m(j) - h2;
                let b = x - self.ring_centre_m(j) + h2;
                let sheet1 = at(y - l / 2.0, a) - at(y + l / 2.0, a);
                let sheet2 = at(y + l / 2.0, b) - at(y - l / 2.0, b);
                k * (sheet1 + sheet2)
            })
            .sum()
    }

    /// B_y (T) at axial position `x_m` on the evaluation radius: both layers.
    pub fn by_t(&self, x_m: f64) -> f64 {
        let (rs, ls) = self.small;
        let (rl, ll) = self.large;
        self.layer_t(x_m, self.radius_m - rs, ls) + self.layer_t(x_m, rl - self.radius_m, ll)
    }

    /// B_y at `n` evenly spaced points over the span: (x m, B T).
    pub fn profile(&self, n: usize) -> Vec<(f64, f64)> {
        let (a, b) = self.span_m();
        let n = n.max(2);
        (0..n)
            .map(|i| {
                let x = a + (b - a) * i as f64 / (n - 1) as f64;
                (x, self.by_t(x))
            })
            .collect()
    }

    /// Mean B_y (T) over an axial length `length_m` centred at `x_m` (Simpson's rule).
    pub fn mean_t(&self, x_m: f64, length_m: f64) -> f64 {
        const N: usize = 64;
        let a = x_m - length_m / 2.0;
        let h = length_m / N as f64;
        let sum: f64 = (0..=N)
            .map(|i| {
                let w = if i == 0 || i == N {
                    1.0
                } else if i % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                w * self.by_t(a + h * i as f64)
            })
            .sum();
        sum * h / 3.0 / length_m
    }

    /// Flux linkage factor of a coil set moved by `stroke_m` from rest, relative to rest: one coil
    /// of `coil_m` per ring, centred on the rings at rest, the coils moving together. The force of
    /// a current is proportional to it (F = B l I summed over the coils).
    pub fn ripple_factor(&self, stroke_m: f64, coil_m: f64) -> f64 {
        let at = |d: f64| -> f64 {
            (0..self.rings)
                .map(|j| self.mean_t(self.ring_centre_m(j) + d, coil_m))
                .sum()
        };
        let rest = at(0.0);
        if rest == 0.0 {
            1.0
        } else {
            at(stroke_m) / rest
        }
    }
}

/// Local maxima of a profile: (x, B) of every point higher than both neighbours.
pub fn peaks(profile: &[(f64, f64)]) -> Vec<(f64, f64)> {
    profile
        .windows(3)
        .filter(|w| w[1].1 > w[0].1 && w[1].1 >= w[2].1)
        .map(|w| w[1])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn six_peaks_one_ring_pitch_apart() {
        let m = MagnetArray::default();
        let p = peaks(&m.profile(9001));
        assert_eq!(p.len(), 6, "{p:?}");
        // One per ring, on its centre but leaning outward (by 1.05 mm at the ends, 0.4 mm
        // inside): a ring's neighbours pull the field down on their side.
        for (j, (x, _)) in p.iter().enumerate() {
            let off = x - m.ring_centre_m(j);
            assert!(off.abs() < 1.1e-3, "peak {j} at {x}");
            assert_eq!(off < 0.0, j < 3, "peak {j} leans outward");
        }
        for pair in p.windows(2) {
            let d = pair[1].0 - pair[0].0;
            assert!((d - m.pitch_m()).abs() < 0.7e-3, "{d}");
        }
        // Symmetric about the array's middle.
        for j in 0..3 {
            assert!((p[j].1 - p[5 - j].1).abs() < 1e-9);
        }
    }

    #[test]
    fn the_field_scales_with_the_remanence() {
        let a = MagnetArray::default();
        let b = MagnetArray {
            remanence_t: 1.44,
            ..a
        };
        for (x, by) in a.profile(101) {
            let want = by * 1.44 / 1.41;
            assert!(
                (b.by_t(x) - want).abs() <= 1e-12 * want.abs().max(1.0),
                "{x}"
            );
        }
    }

    #[test]
    fn a_lone_ring_matches_the_current_sheet_integral() {
        // One ring, a point on its axis line: B_y = B_r / pi [atan((y + l/2) / (h/2)) -
        // atan((y - l/2) / (h/2))] per layer, from integrating Biot-Savart over the two sheets.
        let m = MagnetArray {
            rings: 1,
            ..MagnetArray::default()
        };
        let (rs, l) = m.small;
        let y = m.radius_m - rs;
        let h2 = m.ring_height_m / 2.0;
        let one = m.remanence_t / PI
            * (emsus_math::atan((y + l / 2.0) / h2) - emsus_math::atan((y - l / 2.0) / h2));
        let (rl, ll) = m.large;
        let y2 = rl - m.radius_m;
        let two = m.remanence_t / PI
            * (emsus_math::atan((y2 + ll / 2.0) / h2) - emsus_math::atan((y2 - ll / 2.0) / h2));
        assert!((m.by_t(0.0) - (one + two)).abs() < 1e-12);
    }

    #[test]
    fn the_ripple_factor_is_one_at_rest_and_periodic_inside_the_array() {
        let m = MagnetArray::default();
        assert!((m.ripple_factor(0.0, 9.5e-3) - 1.0).abs() < 1e-12);
        // Half a pitch off, the coils sit on the spacers: less flux.
        assert!(m.ripple_factor(m.pitch_m() / 2.0, 9.5e-3) < 0.9);
    }
}
