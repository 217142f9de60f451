//! A measured road profile: CSV `distance_m,left_m,right_m`, linearly interpolated.

/// Why a profile text is not a usable profile. Lines are 1-based lines of the CSV file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProfileError {
    /// The first line is not the header.
    #[error("line 1: expected the header `distance_m,left_m,right_m`, found `{found}`")]
    Header {
        /// What the first line says.
        found: String,
    },
    /// A row does not hold three finite numbers.
    #[error("line {line}: {message}")]
    Row {
        /// Line of the row.
        line: usize,
        /// What is wrong with it.
        message: String,
    },
    /// Distances must increase strictly from row to row.
    #[error(
        "line {line}: distance {distance_m} m does not increase (the row before is at {previous_m} m)"
    )]
    NotIncreasing {
        /// Line of the row.
        line: usize,
        /// Its distance (m).
        distance_m: f64,
        /// The distance of the row before (m).
        previous_m: f64,
    },
    /// Fewer than two rows.
    #[error("a profile needs at least two rows, found {rows}")]
    TooShort {
        /// Rows found.
        rows: usize,
    },
}

/// The largest height a profile may hold (m): a road surface about its mean line, not an
/// elevation; beyond it the quarter-car models mean nothing (and 1e300 m overflows them).
pub const MAX_HEIGHT_M: f64 = 10.0;

/// The largest distance a profile may hold (m), far beyond any run's road.
pub const MAX_DISTANCE_M: f64 = 1e7;

/// Profile points in increasing distance.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    distance_m: Vec<f64>,
    left_m: Vec<f64>,
    right_m: Vec<f64>,
}

impl Profile {
    /// Parses CSV text. Blank lines and lines starting with `#` are skipped.
    pub fn parse(text: &str) -> Result<Self, ProfileError> {
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let header: Vec<&str> = lines
            .next()
            .map(|(_, l)| l.split(',').map(str::trim).collect())
            .unwrap_or_default();
        if header != ["distance_m", "left_m", "right_m"] {
            return Err(ProfileError::Header {
                found: header.join(","),
            });
        }
        let mut p = Profile {
            distance_m: Vec::new(),
            left_m: Vec::new(),
            right_m: Vec::new(),
        };
        for (line, l) in lines {
            let fields: Vec<&str> = l.split(',').map(str::trim).collect();
            if fields.len() != 3 {
                return Err(ProfileError::Row {
                    line,
                    message: format!("expected 3 comma-separated numbers, found {}", fields.len()),
                });
            }
            let mut v = [0.0; 3];
            for (x, f) in v.iter_mut().zip(&fields) {
                *x = f
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| ProfileError::Row {
                        line,
                        message: format!("`{f}` is not a finite number"),
                    })?;
            }
            for (name, h, text) in [("left_m", v[1], fields[1]), ("right_m", v[2], fields[2])] {
                if h.abs() > MAX_HEIGHT_M {
                    return Err(ProfileError::Row {
                        line,
                        message: format!(
                            "{name} = {text} m is beyond +-{MAX_HEIGHT_M} m: a profile holds the \
                             surface's heights about its mean line (take the elevation out first)"
                        ),
                    });
                }
            }
            if v[0].abs() > MAX_DISTANCE_M {
                return Err(ProfileError::Row {
                    line,
                    message: format!("distance_m = {} m is beyond +-{MAX_DISTANCE_M} m", v[0]),
                });
            }
            if let Some(&previous_m) = p.distance_m.last()
                && v[0] <= previous_m
            {
                return Err(ProfileError::NotIncreasing {
                    line,
                    distance_m: v[0],
                    previous_m,
                });
            }
            p.distance_m.push(v[0]);
            p.left_m.push(v[1]);
            p.right_m.push(v[2]);
        }
        if p.distance_m.len() < 2 {
            return Err(ProfileError::TooShort {
                rows: p.distance_m.len(),
            });
        }
        Ok(p)
    }

    /// First and last distance (m).
    pub fn range_m(&self) -> (f64, f64) {
        (
            self.distance_m[0],
            self.distance_m[self.distance_m.len() - 1],
        )
    }

    /// Linearly interpolated height (m); held at the ends outside the profile.
    pub fn height_m(&self, left: bool, s_m: f64) -> f64 {
        let h = if left { &self.left_m } else { &self.right_m };
        let d = &self.distance_m;
        let i = d.partition_point(|&x| x <= s_m).clamp(1, d.len() - 1);
        let frac = ((s_m - d[i - 1]) / (d[i] - d[i - 1])).clamp(0.0, 1.0);
        h[i - 1] + frac * (h[i] - h[i - 1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profiles_interpolate_linearly() {
        let p = Profile::parse("distance_m,left_m,right_m\n0,0,0\n1,0.1,-0.1\n# c\n\n3,0.1,0.3\n")
            .expect("valid");
        assert!((p.height_m(true, 0.5) - 0.05).abs() < 1e-15);
        assert!((p.height_m(false, 2.0) - 0.1).abs() < 1e-15);
        assert_eq!(p.range_m(), (0.0, 3.0));
    }

    #[test]
    fn malformed_profiles_are_rejected_with_their_line() {
        let cases = [
            ("", "header"),
            ("d,l,r\n0,0,0\n1,0,0\n", "header"),
            ("distance_m,left_m,right_m\n0,0,0\n", "at least two rows"),
            (
                "distance_m,left_m,right_m\n0,0,0\n1,0\n",
                "line 3: expected 3",
            ),
            (
                "distance_m,left_m,right_m\n0,0,0\n1,x,0\n",
                "line 3: `x` is not",
            ),
            (
                "distance_m,left_m,right_m\n0,0,0\n1,nan,0\n",
                "not a finite",
            ),
            (
                "distance_m,left_m,right_m\n0,0,0\n0,0,0\n",
                "line 3: distance 0 m does not increase",
            ),
        ];
        for (text, fragment) in cases {
            let e = Profile::parse(text).expect_err(text).to_string();
            assert!(e.contains(fragment), "`{e}` lacks `{fragment}`");
        }
    }
}
