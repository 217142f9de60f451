//! A mixed-radix FFT of any length (Stockham's autosort form, decimation in frequency): radix 4
//! and 2 for the powers of two, 3 and 5 for the smooth lengths the road uses, and a direct DFT of
//! any other prime factor (slow for a large prime; emsus never asks for one). The twiddles come
//! from [`crate::sin_cos`], so a transform is the same bits on every machine.

use num_complex::Complex64;

/// The plan of a transform of one length: its factors and the twiddles e^(-2 pi i t / n).
#[derive(Debug, Clone)]
pub struct Fft {
    n: usize,
    factors: Vec<usize>,
    twiddles: Vec<Complex64>,
}

impl Fft {
    /// A plan for transforms of length `n` (n >= 1).
    pub fn new(n: usize) -> Self {
        let n = n.max(1);
        let factors = factors(n);
        let tau = 2.0 * std::f64::consts::PI;
        // Only the twiddles the stages read are made (about half of them for the lengths emsus
        // takes: a sine and a cosine each); the others stay zero and are never read.
        let used = used_twiddles(n, &factors);
        let twiddles = (0..n)
            .map(|t| match used[t] {
                true => {
                    let (s, c) = crate::sin_cos(tau * t as f64 / n as f64);
                    Complex64::new(c, -s)
                }
                false => Complex64::new(0.0, 0.0),
            })
            .collect();
        Self {
            n,
            factors,
            twiddles,
        }
    }

    /// The transform's length.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the length is 0 (never: a plan has at least one point).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// X_k = sum_j x_j e^(-2 pi i j k / n), in place; `scratch` is working space of the same
    /// length.
    ///
    /// # Panics
    /// When `data` or `scratch` is not of the plan's length: a caller's bug.
    pub fn forward(&self, data: &mut [Complex64], scratch: &mut [Complex64]) {
        assert!(
            data.len() == self.n && scratch.len() == self.n,
            "an FFT of length {} given {} and {} values",
            self.n,
            data.len(),
            scratch.len()
        );
        let (mut a, mut b) = (data, scratch);
        // After each stage the values are in the other buffer; of an odd number of stages the
        // last is done in place, so that the result ends in the caller's buffer without a copy.
        let count = self.factors.len();
        for (i, st) in stages(self.n, &self.factors).enumerate() {
            if i + 1 == count && count % 2 == 1 {
                self.last_in_place(st.r, a, st.s);
                break;
            }
            self.stage_any(st, a, b);
            std::mem::swap(&mut a, &mut b);
        }
    }

    /// One stage, out of place from `x` into `y`, by its radix.
    fn stage_any(&self, Stage { r, m, s }: Stage, x: &[Complex64], y: &mut [Complex64]) {
        match r {
            4 => self.stage4(x, y, m, s),
            2 => self.stage2(x, y, m, s),
            3 => self.stage_of::<3>(x, y, m, s, |a| self.butterfly3(a)),
            5 => self.stage_of::<5>(x, y, m, s, |a| self.butterfly5(a)),
            _ => self.stage(r, x, y, m, s),
        }
    }

    /// The last stage (m = 1, stride s = n / r) in place: its butterfly q takes x[q + s j] and
    /// gives output k to the same x[q + s k], all with position 0's twiddles. Each radix's
    /// butterfly is its out-of-place stage's, so the bits are the same.
    fn last_in_place(&self, r: usize, x: &mut [Complex64], s: usize) {
        match r {
            4 => self.last_of::<4>(x, s, butterfly4),
            // The last stage of every power of two past 4^k: its halves as slices, unchecked.
            2 => {
                let (x0, x1) = x.split_at_mut(s);
                for (a, b) in x0.iter_mut().zip(&mut x1[..s]) {
                    [*a, *b] = butterfly2([*a, *b]);
                }
            }
            3 => self.last_of::<3>(x, s, |a| self.butterfly3(a)),
            5 => self.last_of::<5>(x, s, |a| self.butterfly5(a)),
            // A direct DFT (a prime emsus never takes): out of place from a copy.
            _ => {
                let source = x.to_vec();
                self.stage(r, &source, x, 1, s);
            }
        }
    }

    /// [`Self::last_in_place`] of radix `R` with `butterfly`, the DFT of R points.
    fn last_of<const R: usize>(
        &self,
        x: &mut [Complex64],
        s: usize,
        butterfly: impl Fn([Complex64; R]) -> [Complex64; R],
    ) {
        for q in 0..s {
            let b = butterfly(std::array::from_fn(|j| x[q + s * j]));
            for (k, bk) in b.into_iter().enumerate() {
                x[q + s * k] = bk;
            }
        }
    }

    /// x_j = sum_k X_k e^(+2 pi i j k / n), unscaled (the forward transform of the conjugates,
    /// conjugated).
    ///
    /// # Panics
    /// As [`Fft::forward`].
    pub fn inverse(&self, data: &mut [Complex64], scratch: &mut [Complex64]) {
        for z in data.iter_mut() {
            *z = z.conj();
        }
        self.forward(data, scratch);
        for z in data.iter_mut() {
            *z = z.conj();
        }
    }

    // A stage of radix r turns the transforms of length r m at stride s (n = r m s) into m s of
    // length r: input j of butterfly (p, q) is x[q + s (p + j m)], its output k goes to
    // y[q + s (r p + k)] times the twiddle e^(-2 pi i p k s / n), whose index p k s is below n.
    // The q of one p are contiguous runs of s values: taken as slices, without an index check.

    /// One stage of radix `r`, any r (a direct DFT of r points per butterfly): from `x` into `y`.
    fn stage(&self, r: usize, x: &[Complex64], y: &mut [Complex64], m: usize, s: usize) {
        // omega_r^t = e^(-2 pi i t / r) = twiddle t n / r.
        let omega: Vec<Complex64> = (0..r).map(|t| self.twiddles[t * (self.n / r)]).collect();
        let mut a = vec![Complex64::new(0.0, 0.0); r];
        for (p, out) in y.chunks_exact_mut(r * s).enumerate() {
            for q in 0..s {
                for (j, aj) in a.iter_mut().enumerate() {
                    *aj = x[q + s * (p + j * m)];
                }
                for (k, o) in out.chunks_exact_mut(s).enumerate() {
                    let mut sum = a[0];
                    for (j, aj) in a.iter().enumerate().skip(1) {
                        sum += aj * omega[(j * k) % r];
                    }
                    o[q] = sum * self.twiddles[p * k * s];
                }
            }
        }
    }

    /// One stage of radix `R` with `butterfly`, the DFT of R points.
    fn stage_of<const R: usize>(
        &self,
        x: &[Complex64],
        y: &mut [Complex64],
        m: usize,
        s: usize,
        butterfly: impl Fn([Complex64; R]) -> [Complex64; R],
    ) {
        for (p, out) in y.chunks_exact_mut(R * s).enumerate() {
            let w: [Option<Complex64>; R] =
                std::array::from_fn(|k| (p > 0 && k > 0).then(|| self.twiddles[p * k * s]));
            for q in 0..s {
                let b = butterfly(std::array::from_fn(|j| x[q + s * (p + j * m)]));
                for (k, (o, bk)) in out.chunks_exact_mut(s).zip(b).enumerate() {
                    o[q] = times(bk, w[k]);
                }
            }
        }
    }

    /// The DFT of three points: omega = e^(-2 pi i / 3) = -1/2 - i sqrt(3)/2.
    #[inline(always)]
    fn butterfly3(&self, [a0, a1, a2]: [Complex64; 3]) -> [Complex64; 3] {
        let sin = -self.twiddles[self.n / 3].im;
        let (t1, d) = (a1 + a2, a1 - a2);
        let t2 = a0 - t1 * 0.5;
        let t3 = Complex64::new(d.im * sin, -d.re * sin);
        [a0 + t1, t2 + t3, t2 - t3]
    }

    /// The DFT of five points, with cos and sin of 2 pi / 5 and 4 pi / 5.
    #[inline(always)]
    fn butterfly5(&self, [a0, a1, a2, a3, a4]: [Complex64; 5]) -> [Complex64; 5] {
        let (w1, w2) = (self.twiddles[self.n / 5], self.twiddles[2 * self.n / 5]);
        let (c1, s1, c2, s2) = (w1.re, -w1.im, w2.re, -w2.im);
        let (t1, t2, t3, t4) = (a1 + a4, a2 + a3, a1 - a4, a2 - a3);
        let m1 = a0 + t1 * c1 + t2 * c2;
        let m2 = a0 + t1 * c2 + t2 * c1;
        // -i z, z = s1 t3 + s2 t4 and s2 t3 - s1 t4.
        let minus_i = |z: Complex64| Complex64::new(z.im, -z.re);
        let n1 = minus_i(t3 * s1 + t4 * s2);
        let n2 = minus_i(t3 * s2 - t4 * s1);
        [a0 + t1 + t2, m1 + n1, m2 + n2, m2 - n2, m1 - n1]
    }

    fn stage2(&self, x: &[Complex64], y: &mut [Complex64], m: usize, s: usize) {
        let (x0, x1) = x.split_at(m * s);
        for (p, ((out, a), b)) in y
            .chunks_exact_mut(2 * s)
            .zip(x0.chunks_exact(s))
            .zip(x1.chunks_exact(s))
            .enumerate()
        {
            // Position 0's twiddles are 1: not multiplied (every butterfly of the last stage).
            let w = (p > 0).then(|| self.twiddles[p * s]);
            let (y0, y1) = out.split_at_mut(s);
            for (((y0, y1), &a), &b) in y0.iter_mut().zip(y1).zip(a).zip(b) {
                let [b0, b1] = butterfly2([a, b]);
                *y0 = b0;
                *y1 = times(b1, w);
            }
        }
    }

    fn stage4(&self, x: &[Complex64], y: &mut [Complex64], m: usize, s: usize) {
        let (x01, x23) = x.split_at(2 * m * s);
        let (x0, x1) = x01.split_at(m * s);
        let (x2, x3) = x23.split_at(m * s);
        let inputs = x0
            .chunks_exact(s)
            .zip(x1.chunks_exact(s))
            .zip(x2.chunks_exact(s).zip(x3.chunks_exact(s)));
        for (p, (out, ((a0, a1), (a2, a3)))) in y.chunks_exact_mut(4 * s).zip(inputs).enumerate() {
            let (w1, w2, w3) = match p {
                0 => (None, None, None),
                _ => (
                    Some(self.twiddles[p * s]),
                    Some(self.twiddles[2 * p * s]),
                    Some(self.twiddles[3 * p * s]),
                ),
            };
            let (y01, y23) = out.split_at_mut(2 * s);
            let (y0, y1) = y01.split_at_mut(s);
            let (y2, y3) = y23.split_at_mut(s);
            // Every slice s long, so that the indexing below is not checked.
            let (y1, y2, y3) = (&mut y1[..s], &mut y2[..s], &mut y3[..s]);
            let (a0, a1, a2, a3) = (&a0[..s], &a1[..s], &a2[..s], &a3[..s]);
            for (q, y0) in y0.iter_mut().enumerate() {
                let [b0, b1, b2, b3] = butterfly4([a0[q], a1[q], a2[q], a3[q]]);
                *y0 = b0;
                y1[q] = times(b1, w1);
                y2[q] = times(b2, w2);
                y3[q] = times(b3, w3);
            }
        }
    }
}

/// The DFT of two points.
#[inline(always)]
fn butterfly2([a0, a1]: [Complex64; 2]) -> [Complex64; 2] {
    [a0 + a1, a0 - a1]
}

/// The DFT of four points, -i z without a multiplication.
#[inline(always)]
fn butterfly4([a0, a1, a2, a3]: [Complex64; 4]) -> [Complex64; 4] {
    let minus_i = |z: Complex64| Complex64::new(z.im, -z.re);
    let (e0, e1) = (a0 + a2, a0 - a2);
    let (o0, o1) = (a1 + a3, minus_i(a1 - a3));
    [e0 + o0, e1 + o1, e0 - o0, e1 - o1]
}

/// One stage of a transform: radix r, m butterflies' positions p, stride s (n = r m s).
#[derive(Debug, Clone, Copy)]
struct Stage {
    r: usize,
    m: usize,
    s: usize,
}

/// The stages of a transform of length `n` with radices `factors`, in order.
fn stages(n: usize, factors: &[usize]) -> impl Iterator<Item = Stage> + '_ {
    factors.iter().scan((1, n), |(stride, len), &r| {
        let st = Stage {
            r,
            m: *len / r,
            s: *stride,
        };
        (*stride, *len) = (*stride * r, *len / r);
        Some(st)
    })
}

/// `z w`, or `z` where the twiddle is 1.
#[inline(always)]
fn times(z: Complex64, w: Option<Complex64>) -> Complex64 {
    match w {
        Some(w) => z * w,
        None => z,
    }
}

/// Which twiddles the stages of `factors` read: p k s of every butterfly (p, k) of a stage at
/// stride s, and a stage's own roots of unity t n / r (the butterflies of 3 and 5 and the direct
/// DFT of other radices read those).
fn used_twiddles(n: usize, factors: &[usize]) -> Vec<bool> {
    let mut used = vec![false; n];
    used[0] = true;
    for Stage { r, m, s } in stages(n, factors) {
        for p in 0..m {
            for k in 1..r {
                used[p * k * s] = true;
            }
        }
        for t in 0..r {
            used[t * (n / r)] = true;
        }
    }
    used
}

/// The radices of `n`: fours first, then a two, threes, fives and any other primes.
fn factors(mut n: usize) -> Vec<usize> {
    let mut out = Vec::new();
    while n.is_multiple_of(4) {
        out.push(4);
        n /= 4;
    }
    let mut p = 2;
    while n > 1 {
        if n.is_multiple_of(p) {
            out.push(p);
            n /= p;
        } else {
            p += 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The DFT by its definition, the angles reduced exactly (j k mod n) before the sine.
    fn dft(x: &[Complex64], sign: f64) -> Vec<Complex64> {
        let n = x.len();
        let tau = 2.0 * std::f64::consts::PI;
        (0..n)
            .map(|k| {
                x.iter()
                    .enumerate()
                    .map(|(j, xj)| {
                        let (s, c) = crate::sin_cos(tau * ((j * k) % n) as f64 / n as f64);
                        xj * Complex64::new(c, sign * s)
                    })
                    .sum()
            })
            .collect()
    }

    fn signal(n: usize) -> Vec<Complex64> {
        (0..n)
            .map(|i| {
                let t = i as f64;
                Complex64::new(
                    (t * 0.618_033_988_75).fract() - 0.5,
                    (t * 0.414_213_562_37).fract() - 0.5,
                )
            })
            .collect()
    }

    #[test]
    fn every_length_gives_the_dft() {
        let lengths = (1..=64).chain([96, 100, 120, 125, 243, 256, 360, 1000, 1024, 4096]);
        for n in lengths {
            let x = signal(n);
            let plan = Fft::new(n);
            let mut scratch = vec![Complex64::new(0.0, 0.0); n];
            let mut f = x.clone();
            plan.forward(&mut f, &mut scratch);
            // Rounding grows as the sum's size: n values of up to 1/2 in each part.
            let tolerance = 1e-13 * n as f64;
            for (k, (g, w)) in f.iter().zip(dft(&x, -1.0)).enumerate() {
                assert!((g - w).norm() < tolerance, "n {n}, k {k}: {g} vs {w}");
            }
            plan.inverse(&mut f, &mut scratch);
            for (j, (g, xj)) in f.iter().zip(&x).enumerate() {
                assert!(
                    (g - xj * n as f64).norm() < tolerance,
                    "inverse, n {n}, j {j}"
                );
            }
        }
    }

    /// The transform as it was before the in-place last stage: every stage out of place, the
    /// result copied back after an odd number of them.
    fn forward_by_copy(plan: &Fft, data: &mut [Complex64], scratch: &mut [Complex64]) {
        let (mut a, mut b) = (data, scratch);
        for st in stages(plan.n, &plan.factors) {
            plan.stage_any(st, a, b);
            std::mem::swap(&mut a, &mut b);
        }
        if plan.factors.len() % 2 == 1 {
            b.copy_from_slice(a);
        }
    }

    #[test]
    fn the_last_stage_in_place_gives_the_same_bits_as_out_of_place() {
        // Odd and even numbers of stages, every radix last, a generic prime last.
        let lengths = (1..=64).chain([96, 100, 120, 125, 243, 256, 360, 1000, 1024, 4096, 8192]);
        for n in lengths.chain([2 * 7 * 11, 4 * 4 * 3, 4 * 5, 8 * 9 * 25, 144_000]) {
            let plan = Fft::new(n);
            let x = signal(n);
            let mut scratch = vec![Complex64::new(0.0, 0.0); n];
            let (mut new, mut old) = (x.clone(), x);
            plan.forward(&mut new, &mut scratch);
            forward_by_copy(&plan, &mut old, &mut scratch);
            let bits = |v: &[Complex64]| -> Vec<(u64, u64)> {
                v.iter().map(|z| (z.re.to_bits(), z.im.to_bits())).collect()
            };
            assert!(bits(&new) == bits(&old), "n {n} ({:?})", plan.factors);
        }
    }

    #[test]
    fn the_radices_multiply_to_the_length() {
        assert_eq!(factors(4096), vec![4; 6]);
        assert_eq!(factors(8192), vec![4, 4, 4, 4, 4, 4, 2]);
        assert_eq!(factors(360), vec![4, 2, 3, 3, 5]);
        assert_eq!(factors(31), vec![31]);
        assert_eq!(factors(1), Vec::<usize>::new());
    }
}
