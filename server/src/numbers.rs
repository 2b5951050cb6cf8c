//! Numbers in messages.

/// `x` as a message shows it: plain when that reads well, else in exponent form (an exposure
/// of 1e308 is not printed as 309 digits).
pub fn readable(x: f64) -> String {
    if x.is_finite() && (x == 0.0 || (1e-4..1e9).contains(&x.abs())) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_well_in_messages() {
        assert_eq!(readable(1.5), "1.5");
        assert_eq!(readable(-64.0), "-64");
        assert_eq!(readable(0.0), "0");
        assert_eq!(readable(1e308), "1e308");
        assert_eq!(readable(-1.7976931348623157e308), "-1.7976931348623157e308");
        assert_eq!(readable(f64::NAN), "NaN");
        assert_eq!(readable(f64::INFINITY), "inf");
    }
}
