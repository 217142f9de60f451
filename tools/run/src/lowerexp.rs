//! `{:e}` (Rust's `LowerExp`: the shortest digits that read back to the same `f64`, as
//! `d.ddde-x`) written by Ryu: `psd.csv` holds tens of thousands of values, and the standard
//! library's Grisu took about 1 200 instructions a value, most of a short run's output time.
//!
//! Both give the shortest digit string that reads back to the value, the nearest one where
//! several are as short, so the text is the same, but for a value exactly half-way between its
//! two nearest shortest strings: Ryu then takes the even last digit, the standard library the
//! upper. Only a value with a short exact decimal expansion can be half-way, so those go to the
//! standard library. The tests hold the whole to `format!("{x:e}")`.

/// Appends `x` as `format!("{x:e}")` would.
pub fn push(out: &mut Vec<u8>, x: f64) {
    if !x.is_finite() || x == 0.0 || may_be_a_tie(x) {
        // NaN, inf, -inf, 0e0, -0e0 and short decimals: rare, left to the standard library.
        use std::io::Write as _;
        // Writing into a Vec cannot fail.
        let _ = write!(out, "{x:e}");
        return;
    }
    let mut buf = ryu::Buffer::new();
    let s = buf.format_finite(x).as_bytes();
    let (negative, s) = match s.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, s),
    };
    // Ryu writes `ddd.ddd`, `0.000ddd`, `de-x` or `d.ddde-x`: its digits and where the point is.
    let (mantissa, exponent) = match s.iter().position(|&b| b == b'e') {
        Some(e) => (&s[..e], parse_exponent(&s[e + 1..])),
        None => (s, 0),
    };
    let mut significant = [0u8; 24];
    let (mut n, mut point, mut leading_zeros) = (0, None, 0);
    for (i, &b) in mantissa.iter().enumerate() {
        match b {
            b'.' => point = Some(i),
            b'0' if n == 0 => leading_zeros += 1,
            _ => {
                significant[n] = b;
                n += 1;
            }
        }
    }
    while n > 1 && significant[n - 1] == b'0' {
        n -= 1;
    }
    // The decimal exponent of the first significant digit.
    let point = point.unwrap_or(mantissa.len()) as i32;
    let mut e = exponent + point - 1 - leading_zeros;
    if negative {
        out.push(b'-');
    }
    out.push(significant[0]);
    if n > 1 {
        out.push(b'.');
        out.extend_from_slice(&significant[1..n]);
    }
    out.push(b'e');
    if e < 0 {
        out.push(b'-');
        e = -e;
    }
    // At most three digits: 5e-324 ..= 1.8e308.
    if e >= 100 {
        out.push(b'0' + (e / 100) as u8);
    }
    if e >= 10 {
        out.push(b'0' + (e / 10 % 10) as u8);
    }
    out.push(b'0' + (e % 10) as u8);
}

/// Whether `x`'s exact decimal expansion may have 18 significant digits or fewer (a tie needs
/// one digit more than a shortest string, which has at most 17). x = m 2^-k with m odd has the
/// digits of m 5^k: at least k log10 5 + (bits of m - 1) log10 2 of them.
fn may_be_a_tie(x: f64) -> bool {
    let bits = x.abs().to_bits();
    let biased = (bits >> 52) as i64;
    let fraction = bits & ((1u64 << 52) - 1);
    let (mantissa, exponent) = match biased {
        0 => (fraction, -1074),
        _ => (fraction | (1u64 << 52), biased - 1075),
    };
    let shift = mantissa.trailing_zeros();
    let (odd, exponent) = (mantissa >> shift, exponent + i64::from(shift));
    if exponent >= 0 {
        return true; // an integer
    }
    let mantissa_bits = 64 - odd.leading_zeros();
    let digits = (-exponent) as f64 * (1.0 - std::f64::consts::LOG10_2)
        + f64::from(mantissa_bits - 1) * std::f64::consts::LOG10_2;
    digits < 19.0
}

fn parse_exponent(s: &[u8]) -> i32 {
    let (sign, digits) = match s.split_first() {
        Some((b'-', rest)) => (-1, rest),
        _ => (1, s),
    };
    sign * digits
        .iter()
        .fold(0i32, |acc, &d| acc * 10 + i32::from(d - b'0'))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ours(x: f64) -> String {
        let mut s = Vec::new();
        push(&mut s, x);
        String::from_utf8(s).expect("ASCII")
    }

    #[test]
    fn special_and_round_values_are_written_as_the_standard_library_writes_them() {
        for x in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            10.0,
            100.0,
            0.1,
            1e-5,
            1e-4,
            1.5e16,
            1e17,
            1e21,
            123456789012345680.0,
            0.1220703125,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN_POSITIVE,
            f64::MAX,
            f64::MIN,
            f64::EPSILON,
            5e-324,
            7762.738266258319,
            1.8450041548442785e-4,
        ] {
            assert_eq!(ours(x), format!("{x:e}"), "{x:?}");
        }
    }

    #[test]
    fn values_half_way_between_two_shortest_strings_are_written_as_the_standard_library_writes_them()
     {
        // 5840389214047026 / 8 = 730048651755878.25 is half-way between ...878.2 and ...878.3 (Ryu: 2, std: 3); and
        // short binary fractions of every size, among them the ties.
        assert_eq!(ours(5840389214047026.0 / 8.0), "7.300486517558783e14");
        let mut checked = 0;
        for j in 0..64 {
            for i in 1..2000u64 {
                let x = (i as f64 * 2f64.powi(-j)) * 10f64.powi(j % 23 - 5);
                assert_eq!(ours(x), format!("{x:e}"), "{x:?}");
                assert_eq!(ours(-x), format!("{:e}", -x), "{x:?}");
                checked += 1;
            }
        }
        assert_eq!(checked, 64 * 1999);
    }

    #[test]
    fn random_values_over_every_exponent_are_written_as_the_standard_library_writes_them() {
        // Random bit patterns (every exponent), and values of the size the spectra have.
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut checked = 0;
        for i in 0..200_000 {
            let bits = next();
            let x = if i % 2 == 0 {
                f64::from_bits(bits)
            } else {
                (bits >> 11) as f64 / (1u64 << 53) as f64 * 10f64.powi((i % 40) - 20)
            };
            assert_eq!(ours(x), format!("{x:e}"), "{x:?} ({bits:#x})");
            checked += 1;
        }
        assert_eq!(checked, 200_000);
    }
}
