//! Helpers shared by the text formats.
//!
//! Text files are parsed as bytes, line by line, with the byte span of every token kept, so
//! a writer can splice new numbers into exactly the spans it changes and leave every other
//! byte — line endings (CRLF stays CRLF), a byte-order mark, comments in another encoding —
//! as it was.

use crate::{Error, Result};
use std::ops::Range;

/// The UTF-8 byte-order mark some editors put at the start of a text file.
pub const BOM: &[u8] = b"\xEF\xBB\xBF";

/// Offset of the first byte after a leading UTF-8 byte-order mark (0 without one).
pub fn bom_len(bytes: &[u8]) -> usize {
    if bytes.starts_with(BOM) {
        BOM.len()
    } else {
        0
    }
}

/// One line of a text file.
#[derive(Clone, Copy, Debug)]
pub struct Line<'a> {
    /// 1-based line number.
    pub no: usize,
    /// Byte offset of the line's first byte in the file.
    pub start: usize,
    /// The line without its `\n` or `\r\n`.
    pub text: &'a [u8],
}

/// The lines of `bytes` from offset `from` (after a byte-order mark, say).
pub fn lines(bytes: &[u8], from: usize) -> impl Iterator<Item = Line<'_>> {
    let mut at = from.min(bytes.len());
    let mut no = 0;
    std::iter::from_fn(move || {
        if at >= bytes.len() {
            return None;
        }
        let start = at;
        let end = bytes[start..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |p| start + p);
        at = end + 1;
        no += 1;
        let mut text = &bytes[start..end];
        if let [rest @ .., b'\r'] = text {
            text = rest;
        }
        Some(Line { no, start, text })
    })
}

/// A whitespace-separated token and its byte span in the file.
#[derive(Clone, Debug)]
pub struct Token<'a> {
    /// Where it is in the file.
    pub span: Range<usize>,
    /// Its bytes.
    pub text: &'a [u8],
}

impl<'a> Line<'a> {
    /// The line's tokens, up to a `#` comment when `comments` is set.
    pub fn tokens(self, comments: bool) -> impl Iterator<Item = Token<'a>> {
        let text = if comments {
            let end = self
                .text
                .iter()
                .position(|&b| b == b'#')
                .unwrap_or(self.text.len());
            &self.text[..end]
        } else {
            self.text
        };
        let base = self.start;
        let mut i = 0;
        std::iter::from_fn(move || {
            while i < text.len() && text[i].is_ascii_whitespace() {
                i += 1;
            }
            if i >= text.len() {
                return None;
            }
            let s = i;
            while i < text.len() && !text[i].is_ascii_whitespace() {
                i += 1;
            }
            Some(Token {
                span: base + s..base + i,
                text: &text[s..i],
            })
        })
    }
}

/// A token as text (only ASCII is meaningful in a number or keyword).
pub fn str_of(tok: &[u8]) -> &str {
    std::str::from_utf8(tok).unwrap_or("\u{FFFD}")
}

/// Parses a float token, naming the line on failure.
pub fn float(tok: Option<&[u8]>, line: usize) -> Result<f32> {
    let t = tok.ok_or_else(|| Error::Format(format!("line {line}: missing coordinate")))?;
    str_of(t)
        .parse::<f32>()
        .map_err(|_| Error::Format(format!("line {line}: '{}' is not a number", str_of(t))))
}

/// Parses an unsigned integer token, naming what it is on failure.
pub fn count(tok: Option<&[u8]>, what: &str) -> Result<u64> {
    let t = tok.ok_or_else(|| Error::Format(format!("missing {what}")))?;
    str_of(t).parse::<u64>().map_err(|_| {
        Error::Format(format!(
            "{what} '{}' is not a non-negative integer",
            str_of(t)
        ))
    })
}

/// Fan triangulation of a polygon (the order faces come out in is the polygon order).
pub fn fan(poly: &[u32], out: &mut Vec<[u32; 3]>) {
    for k in 1..poly.len().saturating_sub(1) {
        out.push([poly[0], poly[k], poly[k + 1]]);
    }
}

/// `bytes` with each span replaced by its text; spans must not overlap (any order).
pub fn splice(bytes: &[u8], mut edits: Vec<(Range<usize>, String)>) -> Vec<u8> {
    edits.sort_by_key(|(r, _)| r.start);
    let extra: usize = edits.iter().map(|(_, s)| s.len()).sum();
    let mut out = Vec::with_capacity(bytes.len() + extra);
    let mut at = 0;
    for (r, s) in edits {
        debug_assert!(r.start >= at, "overlapping splice spans");
        out.extend_from_slice(&bytes[at..r.start]);
        out.extend_from_slice(s.as_bytes());
        at = r.end;
    }
    out.extend_from_slice(&bytes[at..]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_keep_offsets_and_drop_crlf() {
        let b = b"\xEF\xBB\xBFv 1 2\r\n\nf 1\n";
        let ls: Vec<_> = lines(b, bom_len(b)).collect();
        assert_eq!(ls.len(), 3);
        assert_eq!(ls[0].text, b"v 1 2");
        assert_eq!(ls[0].start, 3);
        let toks: Vec<_> = ls[0].tokens(false).collect();
        assert_eq!(&b[toks[2].span.clone()], b"2");
        assert_eq!(ls[2].no, 3);
        let out = splice(b, vec![(toks[2].span.clone(), "3.5".into())]);
        assert_eq!(out, b"\xEF\xBB\xBFv 1 3.5\r\n\nf 1\n");
    }

    #[test]
    fn comments_end_tokens() {
        let b = b"3 1 2 # x y";
        let l = lines(b, 0).next().unwrap();
        assert_eq!(l.tokens(true).count(), 3);
        assert_eq!(l.tokens(false).count(), 6);
    }
}
