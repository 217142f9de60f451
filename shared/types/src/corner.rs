//! Corner naming. The order FL, FR, RL, RR (the paper's A, B, C, D) is the order of every
//! four-element array in emsus: parameters, samples, CSV columns.

use std::fmt;
use std::str::FromStr;

/// One corner of the car.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Corner {
    /// Front left, the paper's A.
    FrontLeft,
    /// Front right, the paper's B.
    FrontRight,
    /// Rear left, the paper's C.
    RearLeft,
    /// Rear right, the paper's D.
    RearRight,
}

impl Corner {
    /// All corners in array order.
    pub const ALL: [Corner; 4] = [
        Corner::FrontLeft,
        Corner::FrontRight,
        Corner::RearLeft,
        Corner::RearRight,
    ];

    /// Index into four-element arrays.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// Short upper-case name: `FL`, `FR`, `RL`, `RR`.
    pub const fn name(self) -> &'static str {
        match self {
            Corner::FrontLeft => "FL",
            Corner::FrontRight => "FR",
            Corner::RearLeft => "RL",
            Corner::RearRight => "RR",
        }
    }

    /// Lower-case suffix used in CSV columns and metric names: `fl`, `fr`, `rl`, `rr`.
    pub const fn suffix(self) -> &'static str {
        match self {
            Corner::FrontLeft => "fl",
            Corner::FrontRight => "fr",
            Corner::RearLeft => "rl",
            Corner::RearRight => "rr",
        }
    }

    /// True for the front axle (FL, FR).
    pub const fn is_front(self) -> bool {
        matches!(self, Corner::FrontLeft | Corner::FrontRight)
    }

    /// True for the left track (FL, RL).
    pub const fn is_left(self) -> bool {
        matches!(self, Corner::FrontLeft | Corner::RearLeft)
    }

    /// The corner on the same track on the other axle: a rear corner's front one and back.
    pub const fn same_track(self) -> Corner {
        match self {
            Corner::FrontLeft => Corner::RearLeft,
            Corner::FrontRight => Corner::RearRight,
            Corner::RearLeft => Corner::FrontLeft,
            Corner::RearRight => Corner::FrontRight,
        }
    }
}

impl fmt::Display for Corner {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A corner name that is none of FL, FR, RL, RR.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown corner `{0}`; expected one of FL, FR, RL, RR")]
pub struct UnknownCorner(pub String);

impl FromStr for Corner {
    type Err = UnknownCorner;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Corner::ALL
            .into_iter()
            .find(|c| c.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| UnknownCorner(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corner_names_round_trip_in_array_order() {
        for (i, c) in Corner::ALL.into_iter().enumerate() {
            assert_eq!(c.index(), i);
            assert_eq!(c.name().parse::<Corner>(), Ok(c));
            assert_eq!(c.suffix().parse::<Corner>(), Ok(c));
        }
        assert!("XX".parse::<Corner>().is_err());
    }
}
