//! Frame ranges in the render-farm syntax (Tractor, Deadline, Nuke): a comma-separated list of
//! items, each a frame `12`, a range `1-100` (both ends included) or a stepped range `1-100x5`
//! (1, 6, 11, ... 96: the end is included only when the step lands on it). Negative frames are
//! written with a leading minus: `-5`, `-5-5`, `-10--2x2`.
//!
//! Frames are rendered in the order written (`10-20,1` renders 10..20 then 1). Refused, with a
//! message naming the bad part: empty items, anything that is not a whole number, reversed
//! ranges (`10-1`), steps that are zero or negative, `x` on a single frame, a frame that two
//! items both name, and more than [`MAX_FRAMES`] frames.

/// The most frames one `--frames` may name (a typo such as `1-1000000` stops here).
pub const MAX_FRAMES: usize = 100_000;

/// Parses a frame list; the error says which part is wrong (without the option's name).
pub fn parse_frames(spec: &str) -> Result<Vec<i64>, String> {
    let spec = spec.trim();
    if spec.is_empty() {
        return Err("no frames given (e.g. 1001-1100, 1-100x5 or 1,5,10-20)".into());
    }
    let mut frames: Vec<i64> = Vec::new();
    // frame -> the item that named it, for duplicate messages.
    let mut seen: std::collections::HashMap<i64, String> = std::collections::HashMap::new();
    for item in spec.split(',') {
        let item = item.trim();
        if item.is_empty() {
            return Err("an empty item (two commas in a row, or a comma at an end)".into());
        }
        for f in parse_item(item)? {
            if let Some(other) = seen.get(&f) {
                return Err(format!("frame {f} is named twice (by \"{other}\" and \"{item}\")"));
            }
            seen.insert(f, item.to_string());
            frames.push(f);
            if frames.len() > MAX_FRAMES {
                return Err(format!("more than {MAX_FRAMES} frames: split the job into chunks"));
            }
        }
    }
    Ok(frames)
}

/// One item: `N`, `A-B` or `A-BxS`.
fn parse_item(item: &str) -> Result<Vec<i64>, String> {
    // The separator is the first '-' after the start's own sign.
    let Some(sep) = item.char_indices().skip(1).find(|&(_, c)| c == '-').map(|(i, _)| i) else {
        if let Some((f, s)) = item.split_once(['x', 'X']) {
            return Err(format!(
                "\"{item}\": a step (x{s}) needs a range such as {f}-{}x{s}",
                f.trim().parse::<i64>().map_or(100, |v| v + 99)
            ));
        }
        return Ok(vec![number(item)?]);
    };
    let start = number(&item[..sep])?;
    let rest = &item[sep + 1..];
    let (end, step) = match rest.split_once(['x', 'X']) {
        Some((e, s)) => (e, Some(s)),
        None => (rest, None),
    };
    // "1-x5": the end is missing; name all of what stands there.
    let end = number(end).map_err(|e| if end.trim().is_empty() { format!("\"{rest}\" is not a frame number") } else { e })?;
    if end < start {
        return Err(format!("\"{item}\" is reversed: it ends before it starts (frames render in increasing order within a range)"));
    }
    let step = match step {
        None => 1,
        Some(s) => {
            let v = number(s).map_err(|_| format!("\"{item}\": the step \"{s}\" is not a whole number"))?;
            if v <= 0 {
                return Err(format!("\"{item}\": the step {v} must be at least 1"));
            }
            v
        }
    };
    let count = (end - start) / step + 1;
    if count as usize > MAX_FRAMES {
        return Err(format!("\"{item}\" names {count} frames, more than {MAX_FRAMES}: split the job into chunks"));
    }
    Ok((0..count).map(|k| start + k * step).collect())
}

fn number(s: &str) -> Result<i64, String> {
    let t = s.trim();
    let digits = t.strip_prefix('-').unwrap_or(t);
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return Err(format!("\"{s}\" is not a frame number"));
    }
    // Frames fit comfortably in 32 bits; bigger numbers are typos.
    match t.parse::<i64>() {
        Ok(v) if v.abs() <= i32::MAX as i64 => Ok(v),
        _ => Err(format!("\"{s}\" is too large for a frame number")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn single_frames_ranges_steps_and_lists() {
        assert_eq!(parse_frames("7"), Ok(vec![7]));
        assert_eq!(parse_frames("1-4"), Ok(vec![1, 2, 3, 4]));
        assert_eq!(parse_frames("1-10x4"), Ok(vec![1, 5, 9]));
        assert_eq!(parse_frames("1-9x4"), Ok(vec![1, 5, 9]));
        assert_eq!(parse_frames("1001-1005X2"), Ok(vec![1001, 1003, 1005]));
        assert_eq!(parse_frames("1,5,10-12"), Ok(vec![1, 5, 10, 11, 12]));
        assert_eq!(parse_frames(" 3 , 1 "), Ok(vec![3, 1]), "order as written, spaces allowed");
        assert_eq!(parse_frames("5-5"), Ok(vec![5]));
    }

    #[test]
    fn negative_frames() {
        assert_eq!(parse_frames("-2"), Ok(vec![-2]));
        assert_eq!(parse_frames("-2-1"), Ok(vec![-2, -1, 0, 1]));
        assert_eq!(parse_frames("-6--2x2"), Ok(vec![-6, -4, -2]));
    }

    #[test]
    fn bad_ranges_name_the_bad_part() {
        let err = |s: &str| parse_frames(s).unwrap_err();
        assert_eq!(err("1-x5"), "\"x5\" is not a frame number");
        assert_eq!(err("1-10xa"), "\"1-10xa\": the step \"a\" is not a whole number");
        assert_eq!(err("abc"), "\"abc\" is not a frame number");
        assert_eq!(err("1-2-3"), "\"2-3\" is not a frame number");
        assert_eq!(err("1.5"), "\"1.5\" is not a frame number");
        assert!(err("10-1").starts_with("\"10-1\" is reversed"), "{}", err("10-1"));
        assert_eq!(err("1-10x0"), "\"1-10x0\": the step 0 must be at least 1");
        assert_eq!(err("1-10x-2"), "\"1-10x-2\": the step -2 must be at least 1");
        assert!(err("5x2").contains("needs a range"), "{}", err("5x2"));
        assert_eq!(err("1-3,2"), "frame 2 is named twice (by \"1-3\" and \"2\")");
        assert_eq!(err("2,2"), "frame 2 is named twice (by \"2\" and \"2\")");
        assert!(err("1,,2").contains("empty item"));
        assert!(err("1,").contains("empty item"));
        assert!(err("").contains("no frames"));
        assert!(err("99999999999").contains("too large"));
        assert!(err("1-200000").contains("more than 100000"));
    }
}
