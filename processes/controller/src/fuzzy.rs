//! Mamdani inference on the universe [-3, 3], exactly as `tests/golden/README.md` defines it:
//! seven triangular sets NB..PB centred at -3..3 with half-width 1, inputs saturated to the
//! universe, AND = min, implication = min (clipping), aggregation = max, centroid.
//!
//! The centroid is computed exactly: on each unit segment [j, j+1] only the sets centred at j and
//! j+1 are non-zero, so the aggregated membership is piecewise linear with breakpoints known in
//! closed form, and the integrals are exact. No sampled universe (scikit-fuzzy samples 6001 points;
//! the golden vectors agree with this to about 1e-3).

/// A linguistic term, by its centre on the universe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i8)]
pub enum Term {
    NB = -3,
    NM = -2,
    NS = -1,
    Z = 0,
    PS = 1,
    PM = 2,
    PB = 3,
}

/// A 7 x 7 rule table: `rules[e][ec]` is the output term for E term `e` and EC term `ec`, both in
/// order NB..PB.
pub type RuleTable = [[Term; 7]; 7];

use Term::*;

/// The paper's Table 8 (C-grade road), used as the Delta-Kp table.
pub const PAPER_TABLE_8: RuleTable = [
    [PB, PB, PM, PM, PS, Z, Z],
    [PB, PB, PM, PS, PS, Z, NS],
    [PM, PM, PS, PS, Z, NS, NS],
    [PM, PM, PS, Z, NS, NM, NM],
    [PS, PS, Z, NS, NS, NM, NM],
    [PS, Z, NS, NM, NM, NM, NB],
    [Z, Z, NM, NM, NM, NB, NB],
];

/// The paper's Table 9 (speed bump): Table 8 with row PM = `PS Z NS NS NM NB NB`.
pub const PAPER_TABLE_9: RuleTable = [
    PAPER_TABLE_8[0],
    PAPER_TABLE_8[1],
    PAPER_TABLE_8[2],
    PAPER_TABLE_8[3],
    PAPER_TABLE_8[4],
    [PS, Z, NS, NS, NM, NB, NB],
    PAPER_TABLE_8[6],
];

/// The classic Delta-Ki table of fuzzy self-tuning PID (project default; the paper prints none).
pub const CLASSIC_DELTA_KI: RuleTable = [
    [NB, NB, NM, NM, NS, Z, Z],
    [NB, NB, NM, NS, NS, Z, Z],
    [NB, NM, NS, NS, Z, PS, PS],
    [NM, NM, NS, Z, PS, PM, PM],
    [NM, NS, Z, PS, PS, PM, PB],
    [Z, Z, PS, PS, PM, PB, PB],
    [Z, Z, PS, PM, PM, PB, PB],
];

/// The classic Delta-Kd table of fuzzy self-tuning PID (project default; the paper prints none).
pub const CLASSIC_DELTA_KD: RuleTable = [
    [PS, NS, NB, NB, NB, NM, PS],
    [PS, NS, NB, NM, NM, NS, Z],
    [Z, NS, NM, NM, NS, NS, Z],
    [Z, NS, NS, NS, NS, NS, Z],
    [Z, Z, Z, Z, Z, Z, Z],
    [PB, NS, PS, PS, PS, PS, PB],
    [PB, PM, PM, PM, PS, PS, PB],
];

/// The smaller of two memberships. Memberships are never NaN nor -0, so this is `f64::min`'s
/// value, as one `minsd` instead of its NaN-handling sequence (the inference takes 17 a table).
#[inline(always)]
fn min(a: f64, b: f64) -> f64 {
    if b < a { b } else { a }
}

/// Memberships of a crisp input in the seven sets, as at most two (index, degree) pairs.
fn fuzzify(x: f64) -> [(usize, f64); 2] {
    let x = x.clamp(-3.0, 3.0) + 3.0; // 0 ..= 6
    // Truncation is floor for x >= 0; through i64, whose conversions are one instruction each.
    let lo = (x as i64).min(5);
    let frac = x - lo as f64;
    let lo = lo as usize;
    [(lo, 1.0 - frac), (lo + 1, frac)]
}

/// Firing strength of each output term (index 0 = NB .. 6 = PB) for inputs `e`, `ec`.
pub fn firing_strengths(rules: &RuleTable, e: f64, ec: f64) -> [f64; 7] {
    strengths([rules], e, ec).map(|w| w.0[0])
}

/// [`firing_strengths`] of `N` tables at once, `w[term]` holding a lane per table. Each
/// strength goes straight into its lane: built per table and copied into the lanes after, they
/// made the inference an eighth slower (the copy through the stack, and each 16-byte load of two
/// lanes waiting for the two 8-byte stores behind it).
#[inline(always)]
fn strengths<const N: usize>(tables: [&RuleTable; N], e: f64, ec: f64) -> [Lanes<N>; 7] {
    let (fe, fec) = (fuzzify(e), fuzzify(ec));
    let mut w = [Lanes([0.0; N]); 7];
    for (re, me) in fe {
        for (rc, mc) in fec {
            let strength = min(me, mc);
            for (lane, rules) in tables.iter().enumerate() {
                let out = &mut w[(rules[re][rc] as i8 + 3) as usize].0[lane];
                // The larger as one `maxsd` (never NaN), not a branch: 5 % of the inference.
                *out = if strength > *out { strength } else { *out };
            }
        }
    }
    w
}

/// `N` values side by side, one per table, with the arithmetic of one applied to each: the
/// centroid of several tables is written once and computed in SIMD lanes, each lane the same
/// operations in the same order as alone (so the same bits).
#[derive(Clone, Copy)]
struct Lanes<const N: usize>([f64; N]);

impl<const N: usize> Lanes<N> {
    #[inline(always)]
    fn zip(mut self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        for (a, b) in self.0.iter_mut().zip(other.0) {
            *a = f(*a, b);
        }
        self
    }

    #[inline(always)]
    fn splat(x: f64) -> Self {
        Lanes([x; N])
    }

    #[inline(always)]
    fn min(self, other: Self) -> Self {
        self.zip(other, min)
    }
}

macro_rules! lanes_op {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const N: usize> std::ops::$trait for Lanes<N> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                self.zip(other, |a, b| a $op b)
            }
        }
        impl<const N: usize> std::ops::$trait<f64> for Lanes<N> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: f64) -> Self {
                self.zip(Lanes::splat(other), |a, b| a $op b)
            }
        }
        impl<const N: usize> std::ops::$trait<Lanes<N>> for f64 {
            type Output = Lanes<N>;
            #[inline(always)]
            fn $method(self, other: Lanes<N>) -> Lanes<N> {
                Lanes::splat(self).zip(other, |a, b| a $op b)
            }
        }
    };
}
lanes_op!(Add, add, +);
lanes_op!(Sub, sub, -);
lanes_op!(Mul, mul, *);
lanes_op!(Div, div, /);

/// Area and first moment about its centre of an edge set (NB or PB: only the half of the triangle
/// inside the universe) clipped at `w`, measured towards the inside of the universe.
#[inline(always)]
fn half_set<const N: usize>(w: Lanes<N>) -> (Lanes<N>, Lanes<N>) {
    let r = 1.0 - w;
    // Plateau w on [0, 1 - w], then the ramp 1 - x on [1 - w, 1].
    let area = w - w * w / 2.0;
    let moment = w * r * r / 2.0 + 1.0 / 6.0 - r * r / 2.0 + r * r * r / 3.0;
    (area, moment)
}

/// Centroid of the clipped-and-max-aggregated output sets with strengths `w` (NB..PB).
///
/// By inclusion-exclusion: at most two sets are non-zero at any point, so the union is the sum of
/// the clipped sets minus the overlaps of neighbours. A clipped interior set is a trapezoid of area
/// w (2 - w) centred on its term; two neighbours clipped at a and b overlap in a trapezoid of area
/// m (1 - m), m = min(a, b, 1/2), centred half-way between them.
#[inline]
pub fn centroid(w: &[f64; 7]) -> f64 {
    centroids(&w.map(|x| Lanes([x]))).0[0]
}

/// [`centroid`] of `N` sets of strengths at once, `w[term]` holding a lane per set.
#[inline(always)]
fn centroids<const N: usize>(w: &[Lanes<N>; 7]) -> Lanes<N> {
    // Independent terms summed as a tree: the sums are short dependency chains.
    let set = |k: usize| w[k] * (2.0 - w[k]);
    let (s1, s2, s3, s4, s5) = (set(1), set(2), set(3), set(4), set(5));
    // An edge set that no rule fired, at every lane (most inferences: the inputs seldom reach
    // the universe's edges), takes the values of a set clipped at zero, folded at compile time.
    let edge = |w: Lanes<N>| match w.0.iter().all(|&x| x == 0.0) {
        true => half_set(Lanes::splat(0.0)),
        false => half_set(w),
    };
    let (a0, m0) = edge(w[0]);
    let (a6, m6) = edge(w[6]);
    let overlap = |j: usize| {
        let m = w[j].min(w[j + 1]).min(Lanes::splat(0.5));
        m * (1.0 - m)
    };
    let (o0, o1, o2, o3, o4, o5) = (
        overlap(0),
        overlap(1),
        overlap(2),
        overlap(3),
        overlap(4),
        overlap(5),
    );
    let area = ((s1 + s2) + (s3 + s4)) + ((s5 + a0) + a6) - ((o0 + o1) + (o2 + o3) + (o4 + o5));
    let moment = ((s5 - s1) * 2.0 + (s4 - s2))
        + 3.0 * (a6 - a0)
        + (m0 - m6)
        + (((o0 - o5) * 2.5 + (o1 - o4) * 1.5) + (o2 - o3) * 0.5);
    area.zip(
        moment,
        |area, moment| if area > 1e-15 { moment / area } else { 0.0 },
    )
}

/// Crisp output in [-3, 3] for inputs `e`, `ec` (saturated to [-3, 3]).
pub fn infer(rules: &RuleTable, e: f64, ec: f64) -> f64 {
    centroid(&firing_strengths(rules, e, ec))
}

/// [`infer`] for several tables at the same inputs, fuzzifying them once and taking the strengths
/// and the centroids side by side, a lane per table.
pub fn infer_all<const N: usize>(tables: [&RuleTable; N], e: f64, ec: f64) -> [f64; N] {
    centroids(&strengths(tables, e, ec)).0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_single_full_rule_gives_its_centre() {
        // e = 0, ec = 0 fires only Z/Z -> Z in Table 8.
        assert!(infer(&PAPER_TABLE_8, 0.0, 0.0).abs() < 1e-12);
        // e = -3, ec = -3 fires NB/NB -> PB, whose set on [-3, 3] is the half triangle 2..3.
        let u = infer(&PAPER_TABLE_8, -3.0, -3.0);
        assert!((u - 8.0 / 3.0).abs() < 1e-12, "{u}");
        // Saturation: far outside the universe is the edge.
        assert_eq!(infer(&PAPER_TABLE_8, -30.0, -30.0), u);
    }

    /// Reference: integrate the piecewise-linear aggregated membership between all of its
    /// breakpoints, segment by segment.
    fn centroid_by_breakpoints(w: &[f64; 7]) -> f64 {
        let (mut area, mut moment) = (0.0, 0.0);
        for j in 0..6 {
            let (a, b) = (w[j], w[j + 1]);
            let mu = |x: f64| a.min(1.0 - x).max(b.min(x));
            let mut bp = [0.0, 1.0, 1.0 - a, b, a, 1.0 - b, 0.5];
            bp.sort_unstable_by(f64::total_cmp);
            for pair in bp.windows(2) {
                let (x0, x1) = (pair[0].clamp(0.0, 1.0), pair[1].clamp(0.0, 1.0));
                let (m0, m1) = (mu(x0), mu(x1));
                let seg = 0.5 * (m0 + m1) * (x1 - x0);
                area += seg;
                moment += (x1 - x0) / 6.0 * (x0 * (2.0 * m0 + m1) + x1 * (m0 + 2.0 * m1))
                    + (j as f64 - 3.0) * seg;
            }
        }
        if area > 0.0 { moment / area } else { 0.0 }
    }

    #[test]
    fn inclusion_exclusion_centroid_matches_breakpoint_integration() {
        let levels = [0.0, 0.1, 0.25, 0.4, 0.5, 0.6, 0.75, 1.0];
        let mut checked = 0;
        for k in 0..7 {
            for &a in &levels {
                for &b in &levels {
                    for &c in &levels {
                        let mut w = [0.0; 7];
                        w[k] = a;
                        w[(k + 1) % 7] = b;
                        w[(k + 3) % 7] = c;
                        let (got, want) = (centroid(&w), centroid_by_breakpoints(&w));
                        assert!((got - want).abs() < 1e-12, "{w:?}: {got} vs {want}");
                        checked += 1;
                    }
                }
            }
        }
        assert_eq!(checked, 7 * 512);
    }

    #[test]
    fn the_tables_side_by_side_give_each_table_alone_bit_for_bit() {
        // Cell edges, centres, the saturation and the plateau's edge at 1/2, and a walk of
        // irregular values through every cell of both inputs.
        let mut inputs = vec![
            -4.0, -3.0, -2.5, -1.0, -0.5, 0.0, 1e-300, 0.5, 2.0, 3.0, 7.0,
        ];
        inputs.extend((0..701).map(|i| -3.5 + 7.0 * (i as f64 * 0.618_033_988_749).fract()));
        let tables = [&PAPER_TABLE_8, &CLASSIC_DELTA_KI, &CLASSIC_DELTA_KD];
        for &e in &inputs {
            for &ec in &inputs {
                let side_by_side = infer_all(tables, e, ec);
                for (rules, got) in tables.iter().zip(side_by_side) {
                    let alone = infer(rules, e, ec);
                    assert_eq!(
                        got.to_bits(),
                        alone.to_bits(),
                        "e {e}, ec {ec}: {got} vs {alone}"
                    );
                }
            }
        }
    }

    #[test]
    fn no_strength_is_minus_zero_so_an_unfired_edge_set_is_a_zero_one() {
        // The centroid takes an edge set whose lanes all compare equal to 0 as clipped at +0;
        // a -0 there would be another set's bits. Inputs of either zero, the edges, cells' ends.
        let mut inputs = vec![
            -0.0,
            0.0,
            -3.0,
            3.0,
            -4.0,
            4.0,
            -1.0,
            1.0,
            -2.0 - 1e-16,
            2.5,
        ];
        inputs.extend((0..301).map(|i| -3.5 + 7.0 * (i as f64 * 0.618_033_988_749).fract()));
        for &e in &inputs {
            for &ec in &inputs {
                for rules in [&PAPER_TABLE_8, &CLASSIC_DELTA_KI, &CLASSIC_DELTA_KD] {
                    for w in firing_strengths(rules, e, ec) {
                        assert!(
                            w >= 0.0 && !(w == 0.0 && w.is_sign_negative()),
                            "{e} {ec}: {w}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn table_9_differs_from_table_8_only_in_row_pm() {
        for r in 0..7 {
            assert_eq!(PAPER_TABLE_8[r] == PAPER_TABLE_9[r], r != 5, "row {r}");
        }
    }
}
