//! The one number formatter of everything armcheck prints for people: at most 7 significant
//! digits, plain for ordinary magnitudes, scientific for very large or small ones, and a word
//! for what is not a number. JSON carries full precision (and `null` for a non-finite value).

/// `x` with at most 7 significant digits, trailing zeros trimmed: `38.04782`, `1.917132`,
/// `2.5e-7`, `1e+200`; `NaN`, `inf` and `-inf` as such.
pub fn num(x: f64) -> String {
    digits(x, 7)
}

/// `x` with at most 3 significant digits (`7.02e-5`, `0.001`, `1.2e3`): for tracking errors
/// and other figures whose last digits carry no information.
pub fn short(x: f64) -> String {
    digits(x, 3)
}

/// `x` with at most `sig` significant digits.
pub fn digits(x: f64, sig: usize) -> String {
    if x.is_nan() {
        return "NaN".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf".into() } else { "-inf".into() };
    }
    if x == 0.0 {
        return "0".into();
    }
    let sig = sig.max(1);
    let exponent = x.abs().log10().floor() as i32;
    if !(-4..7).contains(&exponent) {
        let s = format!("{x:.prec$e}", prec = sig - 1);
        let (mantissa, exp) = s.split_once('e').unwrap_or((&s, "0"));
        let mantissa = trim(mantissa);
        let exp: i32 = exp.parse().unwrap_or(0);
        return if exp >= 0 {
            format!("{mantissa}e+{exp}")
        } else {
            format!("{mantissa}e{exp}")
        };
    }
    let decimals = (sig as i32 - 1 - exponent).max(0) as usize;
    trim(&format!("{x:.decimals$}")).to_string()
}

fn trim(s: &str) -> &str {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    }
}

/// A time (s) with 4 decimals, or [`num`] where that would be long or lose everything.
pub fn time(t: f64) -> String {
    if t.is_finite() && t.abs() < 1e6 && (t == 0.0 || t.abs() >= 1e-3) {
        format!("{t:.4}")
    } else {
        num(t)
    }
}

/// The unit a prismatic joint's quantity takes where a revolute joint's takes `unit`: rad
/// becomes m (rad/s: m/s, ...), N m becomes N.
pub fn prismatic_unit(unit: &str) -> String {
    unit.replacen("rad", "m", 1).replacen("N m", "N", 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes() {
        assert_eq!(num(38.047823456), "38.04782");
        assert_eq!(num(1.9171324), "1.917132");
        assert_eq!(num(500.0), "500");
        assert_eq!(num(1e200), "1e+200");
        assert_eq!(num(99999999999999996973312.0), "1e+23");
        assert_eq!(num(2.5e-7), "2.5e-7");
        assert_eq!(num(-0.00012345678), "-0.0001234568");
        assert_eq!(num(f64::NAN), "NaN");
        assert_eq!(num(f64::NEG_INFINITY), "-inf");
        assert_eq!(short(7.0234e-5), "7.02e-5");
        assert_eq!(time(1.02334), "1.0233");
        assert!(num(f64::MAX).len() <= 16);
    }
}
