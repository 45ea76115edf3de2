//! Helpers shared by the text formats.

use crate::{Error, Result};

/// The file as UTF-8 text (invalid bytes are a format error, not a panic).
pub fn as_text(bytes: &[u8], what: &str) -> Result<String> {
    String::from_utf8(bytes.to_vec())
        .map_err(|e| Error::Format(format!("not a valid {what} text file: {e}")))
}

/// Parses a float token, naming the line on failure.
pub fn float(tok: Option<&str>, line: usize) -> Result<f32> {
    let t = tok.ok_or_else(|| Error::Format(format!("line {line}: missing coordinate")))?;
    t.parse::<f32>()
        .map_err(|_| Error::Format(format!("line {line}: '{t}' is not a number")))
}

/// Parses an unsigned integer token, naming what it is on failure.
pub fn count(tok: Option<&str>, what: &str) -> Result<u64> {
    let t = tok.ok_or_else(|| Error::Format(format!("missing {what}")))?;
    t.parse::<u64>()
        .map_err(|_| Error::Format(format!("{what} '{t}' is not a non-negative integer")))
}

/// Fan triangulation of a polygon (the order faces come out in is the polygon order).
pub fn fan(poly: &[u32], out: &mut Vec<[u32; 3]>) {
    for k in 1..poly.len().saturating_sub(1) {
        out.push([poly[0], poly[k], poly[k + 1]]);
    }
}
