//! `--drag-script FILE`: a timed list of cursor positions that drives the demo's mouse
//! input path as a user would, for tests and recordings.
//!
//! One entry per line, `#` starts a comment:
//!   `T X Y`      at simulated time T [s], the cursor at window pixel (X, Y);
//!   `T @ DX DY`  the same, DX, DY pixels from where the hand was on screen at the first
//!                entry (so a script need not know the camera).
//! The left button is pressed at the first entry and released after the last.

use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Point {
    Absolute(f64, f64),
    FromHand(f64, f64),
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Entry {
    pub t: f64,
    pub at: Point,
}

/// Reads and checks a drag script; the error names the file and the line.
pub fn load(path: &Path) -> Result<Vec<Entry>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("--drag-script {}: {e}", path.display()))?;
    parse(&text).map_err(|e| format!("--drag-script {}: {e}", path.display()))
}

pub fn parse(text: &str) -> Result<Vec<Entry>, String> {
    let mut out: Vec<Entry> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let bad = |what: &str| format!("line {}: {what} (expected `T X Y` or `T @ DX DY`)", n + 1);
        let words: Vec<&str> = line.split_whitespace().collect();
        let num = |w: &str| w.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| bad(&format!("'{w}' is not a number")));
        let (t, at) = match words.as_slice() {
            [t, "@", dx, dy] => (num(t)?, Point::FromHand(num(dx)?, num(dy)?)),
            [t, x, y] => (num(t)?, Point::Absolute(num(x)?, num(y)?)),
            _ => return Err(bad("wrong number of fields")),
        };
        if t < 0.0 || out.last().is_some_and(|e| t < e.t) {
            return Err(bad("times must be >= 0 and not decrease"));
        }
        out.push(Entry { t, at });
    }
    if out.is_empty() {
        return Err("no entries".into());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scripts_parse_and_bad_lines_are_named() {
        let s = parse("# push up\n0.5 @ 0 0\n1.0 @ 0 -60 # halfway\n2 640 200\n").unwrap();
        assert_eq!(s.len(), 3);
        assert_eq!(s[1], Entry { t: 1.0, at: Point::FromHand(0.0, -60.0) });
        assert_eq!(s[2].at, Point::Absolute(640.0, 200.0));
        assert!(parse("1 2\n").unwrap_err().contains("line 1"));
        assert!(parse("1 2 3\n0.5 2 3\n").unwrap_err().contains("line 2: times"));
        assert!(parse("1 x 3\n").unwrap_err().contains("'x' is not a number"));
        assert!(parse("# nothing\n").unwrap_err().contains("no entries"));
    }
}
