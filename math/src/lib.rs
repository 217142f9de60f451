//! The arithmetic behind emsus's results that must be the same bits wherever a run is made: a
//! sweep's tables on a workstation and on every node of a cluster.
//!
//! Rust's `f64::sin`, `cos`, `exp`, `tan`, `powf` and the like call the C library, and glibc
//! chooses their code when the program starts, by the CPU: with FMA and AVX2 it runs other code
//! than without, whose last bits differ for some arguments (so does another version of the C
//! library, or another one). A C road of 120 s then gave a different `summary.json` on the same
//! machine with glibc's FMA code turned off. These functions are `libm`'s, the Rust port of musl's:
//! the same operations on every CPU. The FFT is written here for the same reason: rustfft
//! computes its twiddles with `f64::cos` and `sin`.
//!
//! Square roots need nothing of this: IEEE 754 rounds them correctly everywhere. This crate must
//! not read a clock, do I/O or know about the bus.

mod fft;
pub mod welch;

pub use fft::Fft;
pub use num_complex::Complex64;

/// sin x.
#[inline]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}

/// cos x.
#[inline]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}

/// (sin x, cos x).
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

/// tan x.
#[inline]
pub fn tan(x: f64) -> f64 {
    libm::tan(x)
}

/// atan x.
#[inline]
pub fn atan(x: f64) -> f64 {
    libm::atan(x)
}

/// e^x.
#[inline]
pub fn exp(x: f64) -> f64 {
    libm::exp(x)
}

/// The natural logarithm of x.
#[inline]
pub fn ln(x: f64) -> f64 {
    libm::log(x)
}

/// x^y.
#[inline]
pub fn powf(x: f64, y: f64) -> f64 {
    libm::pow(x, y)
}

/// `r e^(i theta)`, as `Complex64::from_polar` (which calls the C library).
#[inline]
pub fn from_polar(r: f64, theta: f64) -> Complex64 {
    let (s, c) = sin_cos(theta);
    Complex64::new(r * c, r * s)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::disallowed_methods)]
    use super::*;

    #[test]
    fn the_functions_agree_with_the_c_librarys_to_an_ulp() {
        let ulps = |a: f64, b: f64| (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs();
        for i in 1..20_000 {
            let x = (i as f64 * 0.618_033_988_749_894_9).fract() * 40.0 - 20.0;
            assert!(ulps(sin(x), x.sin()) <= 1, "sin {x}");
            assert!(ulps(cos(x), x.cos()) <= 1, "cos {x}");
            assert!(ulps(tan(x), x.tan()) <= 1, "tan {x}");
            assert!(ulps(atan(x), x.atan()) <= 1, "atan {x}");
            assert!(ulps(exp(x), x.exp()) <= 1, "exp {x}");
            assert_eq!(sin_cos(x), (sin(x), cos(x)));
            let y = x.abs() / 7.0;
            assert!(ulps(powf(10.0, y), 10f64.powf(y)) <= 1, "pow {y}");
        }
        let z = from_polar(2.0, 0.5);
        assert_eq!((z.re, z.im), (2.0 * cos(0.5), 2.0 * sin(0.5)));
    }
}
