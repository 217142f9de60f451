//! The paper's L9 orthogonal experiment (Tables 1-3), recomputed from Table 2's forces.
//!
//! Table 3 as printed does not follow from Table 2: its column headings name other factors
//! ("height of coil 2", "thickness of coil 2", "height of soft iron ring") than Table 1's, and each
//! of its level sums K is 60 N above the sum of Table 2's forces (543 for 483, ...), so its means
//! are 20 N too high. The ranges R, the order B > A > C and the optimum A3 B3 C2 are unaffected:
//! a constant offset cancels in them.

/// Table 1: the levels (mm) of factor A (ring height), B (ring radial length), C (coil height).
pub const LEVELS_MM: [[f64; 3]; 3] = [[10.5, 11.5, 12.5], [10.0, 11.0, 12.0], [5.5, 9.5, 12.5]];
/// The factors' names.
pub const FACTORS: [&str; 3] = ["A ring height", "B ring radial length", "C coil height"];
/// Table 2: the level (0-based) of A, B, C in each of the nine simulations.
pub const L9: [[usize; 3]; 9] = [
    [0, 0, 0],
    [0, 1, 1],
    [0, 2, 2],
    [1, 0, 1],
    [1, 1, 2],
    [1, 2, 0],
    [2, 0, 2],
    [2, 1, 0],
    [2, 2, 1],
];
/// Table 2: the magnetic force of each simulation (N).
pub const FORCES_N: [f64; 9] = [
    156.0, 171.0, 156.0, 135.0, 159.0, 171.0, 165.0, 150.0, 180.0,
];

/// The range analysis of an L9 experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct Analysis {
    /// K_jk: sum of the results at level k of factor j.
    pub sums: [[f64; 3]; 3],
    /// Mean of the results at level k of factor j.
    pub means: [[f64; 3]; 3],
    /// R_j: range of factor j's means.
    pub ranges: [f64; 3],
    /// Factors by decreasing range (0 = A).
    pub order: [usize; 3],
    /// The best level (0-based) of each factor: the largest mean force.
    pub optimum: [usize; 3],
}

/// The range analysis of `results` on the design `design`.
pub fn analyse(design: &[[usize; 3]; 9], results: &[f64; 9]) -> Analysis {
    let mut sums = [[0.0; 3]; 3];
    let mut counts = [[0u32; 3]; 3];
    for (levels, r) in design.iter().zip(results) {
        for (j, &k) in levels.iter().enumerate() {
            sums[j][k] += r;
            counts[j][k] += 1;
        }
    }
    let means: [[f64; 3]; 3] =
        std::array::from_fn(|j| std::array::from_fn(|k| sums[j][k] / f64::from(counts[j][k])));
    let ranges = means.map(|m| {
        m.iter().copied().fold(f64::MIN, f64::max) - m.iter().copied().fold(f64::MAX, f64::min)
    });
    let mut order = [0, 1, 2];
    order.sort_by(|&a, &b| ranges[b].total_cmp(&ranges[a]));
    let optimum = means.map(|m| (0..3).max_by(|&a, &b| m[a].total_cmp(&m[b])).unwrap_or(0));
    Analysis {
        sums,
        means,
        ranges,
        order,
        optimum,
    }
}

/// The paper's experiment.
pub fn paper() -> Analysis {
    analyse(&L9, &FORCES_N)
}

/// Table 3 as printed: K for A, B, C (the columns in order) at levels 1-3.
pub const PRINTED_SUMS: [[f64; 3]; 3] = [
    [543.0, 525.0, 555.0],
    [516.0, 540.0, 567.0],
    [537.0, 546.0, 540.0],
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_2_gives_a3_b3_c2_and_b_before_a_before_c() {
        let a = paper();
        assert_eq!(a.optimum, [2, 2, 1]);
        assert_eq!(a.order, [1, 0, 2]);
        assert_eq!(a.ranges, [10.0, 17.0, 3.0]);
        assert_eq!(a.sums[0], [483.0, 465.0, 495.0]);
        // The printed sums are each 60 N above.
        for (row, printed) in a.sums.iter().zip(PRINTED_SUMS) {
            for (k, p) in row.iter().zip(printed) {
                assert_eq!(p - k, 60.0);
            }
        }
    }

    #[test]
    fn the_analysis_follows_the_data() {
        // Make C decisive: its level 3 adds 100 N.
        let mut forces = FORCES_N;
        for (f, levels) in forces.iter_mut().zip(&L9) {
            if levels[2] == 2 {
                *f += 100.0;
            }
        }
        let a = analyse(&L9, &forces);
        assert_eq!(a.order[0], 2);
        assert_eq!(a.optimum[2], 2);
    }
}
