//! `emsus magnet`: the actuator's design tools. The field of the magnet model along the air gap,
//! the force characteristics, and the L9 orthogonal analysis recomputed from the paper's Table 2.

use std::fmt::Write as _;

use emsus_actuator::Actuator;
use emsus_actuator::magnet::{MagnetArray, peaks};
use emsus_actuator::orthogonal;
use emsus_types::scenario::ActuatorParams;

/// The paper's numbers for B_y along the gap (mT): its model, and its FEM.
pub(crate) const PAPER_MODEL_MT: (f64, f64) = (51.73, 788.49);
/// The paper's FEM range along the gap (mT).
pub(crate) const PAPER_FEM_MT: (f64, f64) = (100.0, 650.0);

/// What `emsus magnet field` prints.
pub fn field(m: &MagnetArray, points: usize, csv: bool) -> String {
    let profile = m.profile(points);
    let mut out = String::new();
    if csv {
        out.push_str("x_mm,b_t\n");
        for (x, b) in &profile {
            let _ = writeln!(out, "{},{}", x * 1e3, b);
        }
        return out;
    }
    let (min, max) = profile
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &(_, b)| {
            (lo.min(b), hi.max(b))
        });
    let (a, b) = m.span_m();
    let _ = writeln!(
        out,
        "B_y along the air gap at r = {:.2} mm, x from {:.2} to {:.2} mm (B_r = {} T, {} points)",
        m.radius_m * 1e3,
        a * 1e3,
        b * 1e3,
        m.remanence_t,
        profile.len()
    );
    let _ = writeln!(
        out,
        "min {:.2} mT, max {:.2} mT; paper's model {:.2} ... {:.2} mT, its FEM about {:.0} ... {:.0} mT",
        min * 1e3,
        max * 1e3,
        PAPER_MODEL_MT.0,
        PAPER_MODEL_MT.1,
        PAPER_FEM_MT.0,
        PAPER_FEM_MT.1
    );
    let _ = writeln!(out, "peaks (ring pitch {:.1} mm):", m.pitch_m() * 1e3);
    for (j, (x, b)) in peaks(&profile).iter().enumerate() {
        let _ = writeln!(
            out,
            "  {}: x = {:7.2} mm (ring centre {:6.2} mm)  B_y = {:7.2} mT",
            j + 1,
            x * 1e3,
            m.ring_centre_m(j) * 1e3,
            b * 1e3
        );
    }
    out
}

/// The currents of the characteristic (A): -1.8 to 1.8 in steps of 0.1.
fn currents() -> impl Iterator<Item = f64> {
    (-18..=18).map(|i| f64::from(i) / 10.0)
}

/// Strokes of the displacement curves (mm): -20 to 20 in steps of 1.
fn strokes_mm() -> impl Iterator<Item = f64> {
    (-20..=20).map(f64::from)
}

/// The currents of the paper's Figure 9 (A).
const FIGURE_9_A: [f64; 3] = [0.5, 1.0, 1.5];

/// What `emsus magnet force` prints.
pub fn force(p: &ActuatorParams, csv: bool) -> String {
    let a = Actuator::new(p);
    let mut out = String::new();
    if csv {
        out.push_str("current_a,force_n\n");
        for i in currents() {
            let _ = writeln!(out, "{i},{}", a.force_n(i, 0.0));
        }
        out.push_str("\nstroke_mm,force_0.5a_n,force_1.0a_n,force_1.5a_n\n");
        for s in strokes_mm() {
            let f = FIGURE_9_A.map(|i| a.force_n(i, s * 1e-3).to_string());
            let _ = writeln!(out, "{s},{}", f.join(","));
        }
        return out;
    }
    let _ = writeln!(out, "current-force characteristic at zero stroke:");
    for (i, paper) in [(1.0, 122.2), (-1.0, -122.0), (1.8, 220.9), (-1.8, -219.8)] {
        let f = a.force_n(i, 0.0);
        let _ = writeln!(
            out,
            "  {i:5.1} A: {f:8.2} N   paper {paper:7.1} N   ({:+.2} %)",
            (f - paper) / paper.abs() * 100.0
        );
    }
    let _ = writeln!(
        out,
        "force lost per mm of stroke (Figure 9){}:",
        if p.ripple {
            ", with the field ripple on (the scenario's `actuator.ripple`)"
        } else {
            ""
        }
    );
    for (i, paper) in FIGURE_9_A.iter().zip([0.187, 0.376, 0.618]) {
        let slope = (a.force_n(*i, 0.0) - a.force_n(*i, 0.010)) / 10.0;
        let _ = writeln!(out, "  {i:3.1} A: {slope:.3} N/mm   paper {paper:.3} N/mm");
    }
    let m = MagnetArray::default();
    let coil = 9.5e-3;
    let _ = writeln!(
        out,
        "field ripple (scenario `actuator.ripple`, off by default): force factor of the coils \
         moved off the rings, from the magnet model at mid-gap:"
    );
    for s in [
        0.0,
        2.0,
        4.0,
        6.0,
        m.pitch_m() * 500.0,
        10.0,
        m.pitch_m() * 1e3,
    ] {
        let _ = writeln!(
            out,
            "  stroke {s:5.2} mm: {:.3}",
            m.ripple_factor(s * 1e-3, coil)
        );
    }
    out
}

/// What `emsus magnet orthogonal` prints.
pub fn orthogonal_table() -> String {
    let a = orthogonal::paper();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "L9 orthogonal experiment, recomputed from Table 2's forces (N): {:?}",
        orthogonal::FORCES_N
    );
    let _ = writeln!(
        out,
        "{:<12}{:>22}{:>26}{:>18}",
        "",
        orthogonal::FACTORS[0],
        orthogonal::FACTORS[1],
        orthogonal::FACTORS[2]
    );
    let row = |name: &str, v: [f64; 3], out: &mut String| {
        let _ = writeln!(out, "{name:<12}{:>22.1}{:>26.1}{:>18.1}", v[0], v[1], v[2]);
    };
    for k in 0..3 {
        row(&format!("K{}", k + 1), a.sums.map(|s| s[k]), &mut out);
    }
    for k in 0..3 {
        row(&format!("mean K{}", k + 1), a.means.map(|s| s[k]), &mut out);
    }
    row("range R", a.ranges, &mut out);
    let letter = |j: usize| ["A", "B", "C"][j];
    let order: Vec<&str> = a.order.iter().map(|&j| letter(j)).collect();
    let _ = writeln!(out, "order: {}", order.join(" > "));
    let optimum: String = (0..3)
        .map(|j| format!("{}{}", letter(j), a.optimum[j] + 1))
        .collect();
    let mm: Vec<String> = (0..3)
        .map(|j| format!("{} mm", orthogonal::LEVELS_MM[j][a.optimum[j]]))
        .collect();
    let _ = writeln!(out, "optimum: {optimum} ({})", mm.join(", "));
    let _ = writeln!(
        out,
        "paper's Table 3: sums K {:?} (A), {:?} (B), {:?} (C): each 60 N above Table 2's, so its \
         means are 20 N high; its column headings (coil 2 height and thickness, soft iron ring \
         height) are not Table 1's factors. The ranges, the order and the optimum agree.",
        orthogonal::PRINTED_SUMS[0],
        orthogonal::PRINTED_SUMS[1],
        orthogonal::PRINTED_SUMS[2]
    );
    out
}

/// The magnet array of `emsus magnet field`'s options.
pub fn array(remanence_t: f64, radius_mm: Option<f64>) -> MagnetArray {
    MagnetArray {
        remanence_t,
        radius_m: radius_mm.map_or(MagnetArray::GAP_MIDDLE_M, |r| r * 1e-3),
        ..MagnetArray::default()
    }
}
