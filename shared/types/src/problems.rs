//! Problems found in a scenario: each names its key and says what was expected. Validation
//! collects every one, not the first only.

use crate::Corner;

/// One problem in a scenario.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// Dotted key path, e.g. `vehicle.body_mass_kg`.
    pub key: String,
    /// What is wrong and what is expected.
    pub message: String,
}

/// Collects problems; helpers for the common checks.
#[derive(Debug, Default)]
pub struct Problems(pub(crate) Vec<Problem>);

impl Problems {
    /// Adds a problem at `key`.
    pub fn add(&mut self, key: &str, message: String) {
        self.0.push(Problem {
            key: key.to_string(),
            message,
        });
    }

    /// Whether `v` is finite; a problem if not.
    pub fn finite(&mut self, key: &str, v: f64) -> bool {
        if v.is_finite() {
            true
        } else {
            self.add(key, format!("must be a finite number, got {v}"));
            false
        }
    }

    /// A problem unless `v` is finite and greater than 0.
    pub fn positive(&mut self, key: &str, v: f64) {
        if self.finite(key, v) && v <= 0.0 {
            self.add(key, format!("must be greater than 0, got {v}"));
        }
    }

    /// A problem unless `v` is finite and 0 or greater.
    pub fn non_negative(&mut self, key: &str, v: f64) {
        if self.finite(key, v) && v < 0.0 {
            self.add(key, format!("must be 0 or greater, got {v}"));
        }
    }

    /// A problem for each corner's value that is not finite and greater than 0.
    pub fn positive4(&mut self, key: &str, v: &[f64; 4]) {
        for (c, x) in Corner::ALL.iter().zip(v) {
            if !x.is_finite() || *x <= 0.0 {
                self.add(
                    key,
                    format!("the {c} value must be a finite number greater than 0, got {x}"),
                );
            }
        }
    }

    /// A key that was given although it does not apply to the chosen kind.
    pub fn not_for<T>(&mut self, key: &str, v: &Option<T>, kind: &str) {
        if v.is_some() {
            self.add(
                key,
                format!("does not apply to kind = \"{kind}\"; remove it"),
            );
        }
    }
}
