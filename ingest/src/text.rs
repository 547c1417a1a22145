//! Fast ASCII number parsing for the text scan formats (PTX, PTS, ASCII PLY).
//!
//! Decimal numbers of at most 15 significant digits with a decimal exponent
//! within ±22 are converted exactly by one IEEE multiplication or division
//! (Clinger's fast path: both operands are exact doubles, so the single
//! rounding gives the correctly rounded result). Everything else (exponents,
//! long mantissas, `nan`, `inf`) falls back to the standard library parser,
//! so results always equal `str::parse::<f64>`.

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// Parse one token as f64; `None` if it is not a number.
#[inline]
pub fn parse_f64(tok: &[u8]) -> Option<f64> {
    let (neg, digits) = match tok.first() {
        Some(b'-') => (true, &tok[1..]),
        Some(b'+') => (false, &tok[1..]),
        _ => (false, tok),
    };
    let mut mantissa: u64 = 0;
    let mut n_digits = 0u32;
    let mut frac_digits = 0u32;
    let mut seen_dot = false;
    let mut seen_digit = false;
    for &b in digits {
        match b {
            b'0'..=b'9' => {
                seen_digit = true;
                if mantissa == 0 && b == b'0' {
                    // Leading zeros do not count towards the 15 digits.
                } else {
                    n_digits += 1;
                }
                mantissa = mantissa.wrapping_mul(10).wrapping_add((b - b'0') as u64);
                if seen_dot {
                    frac_digits += 1;
                }
            }
            b'.' if !seen_dot => seen_dot = true,
            _ => return parse_slow(tok),
        }
    }
    if !seen_digit {
        return parse_slow(tok);
    }
    if n_digits > 15 || frac_digits > 22 {
        return parse_slow(tok);
    }
    let v = mantissa as f64 / POW10[frac_digits as usize];
    Some(if neg { -v } else { v })
}

#[cold]
fn parse_slow(tok: &[u8]) -> Option<f64> {
    std::str::from_utf8(tok).ok()?.parse::<f64>().ok()
}

/// Parse an unsigned integer token.
#[inline]
pub fn parse_u64(tok: &[u8]) -> Option<u64> {
    if tok.is_empty() || tok.len() > 19 {
        return std::str::from_utf8(tok).ok()?.parse().ok();
    }
    let mut v: u64 = 0;
    for &b in tok {
        if !b.is_ascii_digit() {
            return None;
        }
        v = v * 10 + (b - b'0') as u64;
    }
    Some(v)
}

#[inline]
fn is_space(b: u8) -> bool {
    b == b' ' || b == b'\t' || b == b'\r' || b == b'\n' || b == b','
}

/// Split a line into at most `out.len()` numbers; returns how many tokens the
/// line has (which may exceed `out.len()`), or `Err(token_index)` when a token
/// is not a number.
#[inline]
pub fn parse_numbers(line: &[u8], out: &mut [f64]) -> Result<usize, usize> {
    let mut i = 0;
    let mut n = 0;
    let len = line.len();
    while i < len {
        while i < len && is_space(line[i]) {
            i += 1;
        }
        if i >= len {
            break;
        }
        let start = i;
        while i < len && !is_space(line[i]) {
            i += 1;
        }
        if n < out.len() {
            out[n] = parse_f64(&line[start..i]).ok_or(n)?;
        }
        n += 1;
    }
    Ok(n)
}

/// Number of whitespace-separated tokens in a line.
pub fn count_tokens(line: &[u8]) -> usize {
    line.split(|&b| is_space(b))
        .filter(|t| !t.is_empty())
        .count()
}

/// Trim trailing `\r` and surrounding blanks.
pub fn trim(line: &[u8]) -> &[u8] {
    let mut s = 0;
    let mut e = line.len();
    while s < e && is_space(line[s]) {
        s += 1;
    }
    while e > s && is_space(line[e - 1]) {
        e -= 1;
    }
    &line[s..e]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agrees_with_the_standard_parser() {
        let cases = [
            "0",
            "-0",
            "1",
            "0.5",
            "-3.034408",
            "636110.300003",
            "849345.050003",
            "123456789012345",
            "1234567890123456",
            "0.000000000000000000000001",
            "1e-3",
            "2.5E+10",
            "nan",
            "inf",
            "-inf",
            "000123.4500",
            ".5",
            "5.",
            "+7.25",
            "0.1",
            "0.2",
            "0.3",
            "9007199254740993",
            "3.141592653589793",
        ];
        for c in cases {
            let ours = parse_f64(c.as_bytes());
            let std = c.parse::<f64>().ok();
            match (ours, std) {
                (Some(a), Some(b)) if a.is_nan() && b.is_nan() => {}
                (a, b) => assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits), "{c}"),
            }
        }
        for bad in ["", "-", ".", "1.2.3", "abc", "1-2"] {
            assert_eq!(parse_f64(bad.as_bytes()), None, "{bad:?}");
        }
    }

    #[test]
    fn random_decimals_round_like_std() {
        // A small LCG gives reproducible decimal strings of varied length.
        let mut s: u64 = 0x9E3779B97F4A7C15;
        for _ in 0..20000 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let int = (s >> 40) % 100000;
            let frac = (s >> 8) % 1_000_000;
            let digits = (s % 7) as usize;
            let txt = format!("{}{}.{:06}", if s & 1 == 1 { "-" } else { "" }, int, frac);
            let txt = &txt[..txt.len() - digits];
            let ours = parse_f64(txt.as_bytes()).unwrap();
            assert_eq!(
                ours.to_bits(),
                txt.parse::<f64>().unwrap().to_bits(),
                "{txt}"
            );
        }
    }

    #[test]
    fn splits_lines() {
        let mut out = [0.0; 7];
        assert_eq!(parse_numbers(b"1 2.5\t-3 0.5\r", &mut out), Ok(4));
        assert_eq!(&out[..4], &[1.0, 2.5, -3.0, 0.5]);
        assert_eq!(parse_numbers(b"1 x 3", &mut out), Err(1));
        assert_eq!(count_tokens(b"  12  "), 1);
    }
}
