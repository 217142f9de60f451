//! The emsus version as a number carried in the handshake, so that a role of another version is
//! refused instead of stepping a run whose layouts or models it does not share.

/// The version text, e.g. `0.1.0`.
pub const TEXT: &str = env!("CARGO_PKG_VERSION");

/// The version as one number: major, minor and patch in 16 bits each.
pub const CODE: u64 = code(TEXT);

/// The number of a `major.minor.patch` text (anything after the patch is left out).
pub const fn code(text: &str) -> u64 {
    let b = text.as_bytes();
    let (mut parts, mut part, mut i) = ([0u64; 3], 0, 0);
    while i < b.len() && part < 3 {
        match b[i] {
            b'.' => part += 1,
            d @ b'0'..=b'9' => parts[part] = parts[part] * 10 + (d - b'0') as u64,
            _ => break,
        }
        i += 1;
    }
    (parts[0] << 32) | (parts[1] << 16) | parts[2]
}

/// The text of a [`CODE`].
pub fn text(code: u64) -> String {
    format!("{}.{}.{}", code >> 32, (code >> 16) & 0xffff, code & 0xffff)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_version_code_reads_back_as_its_text() {
        assert_eq!(text(code("1.22.333")), "1.22.333");
        assert_eq!(text(code("0.10.0-rc.1")), "0.10.0");
        assert_eq!(text(CODE), TEXT.split('-').next().unwrap_or(TEXT));
        assert!(code("0.2.0") > code("0.1.9"));
    }
}
