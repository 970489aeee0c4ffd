//! One line of `r g b` input, as `uplift query` reads it for surfaces and lights alike: three
//! numbers split by white space or commas; blank lines and `#` comments carry none.

/// The three numbers of `line`, `None` for a blank or comment line, or what is wrong with it.
pub fn parse(line: &str) -> Result<Option<[f64; 3]>, String> {
    let t = line.trim();
    if t.is_empty() || t.starts_with('#') {
        return Ok(None);
    }
    let fields: Vec<&str> = t
        .split(|c: char| c.is_whitespace() || c == ',')
        .filter(|s| !s.is_empty())
        .collect();
    if fields.len() != 3 {
        return Err(format!(
            "expected 3 values `r g b`, found {}: {t:?}",
            fields.len()
        ));
    }
    let mut v = [0f64; 3];
    for (slot, f) in v.iter_mut().zip(&fields) {
        *slot = f.parse().map_err(|_| format!("{f:?} is not a number"))?;
    }
    Ok(Some(v))
}

#[cfg(test)]
mod tests {
    use super::parse;

    #[test]
    fn lines() {
        assert_eq!(parse("  "), Ok(None));
        assert_eq!(parse("# r g b"), Ok(None));
        assert_eq!(parse("0.1 0.2,0.3"), Ok(Some([0.1, 0.2, 0.3])));
        assert_eq!(parse("1, 2 , 3e2"), Ok(Some([1.0, 2.0, 300.0])));
        assert!(parse("1 2").is_err_and(|e| e.contains("found 2")));
        assert!(parse("1 2 x").is_err_and(|e| e.contains("\"x\" is not a number")));
        assert!(parse("NaN 1 2").is_ok_and(|v| v.is_some_and(|v| v[0].is_nan())));
    }
}
