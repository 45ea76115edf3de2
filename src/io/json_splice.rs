//! Edits to JSON text that leave every untouched byte as it was.
//!
//! A glTF rewrite changes a handful of values (accessor bounds, buffer URIs). Re-serialising
//! a parsed document would re-print every other number (a double printed back can differ in
//! its last digit) and reflow the file, so instead the few values are located by path in the
//! original text and spliced.

use super::text;
use std::ops::Range;

/// One step of a path: an object key or an array index.
#[derive(Clone, Copy, Debug)]
pub enum Seg<'a> {
    /// An object member.
    Key(&'a str),
    /// An array element.
    Index(usize),
}

/// A change to a JSON document.
#[derive(Clone, Debug)]
pub enum Edit<'a> {
    /// Set the member `key` of the object at `path` to the JSON text `value` (added at the
    /// end of the object when absent).
    Set(Vec<Seg<'a>>, &'a str, String),
    /// Remove the member `key` of the object at `path` (nothing when absent).
    Remove(Vec<Seg<'a>>, &'a str),
}

/// An object member: (span from key to value end, key, value span).
type Member = (Range<usize>, String, Range<usize>);

struct Scanner<'a> {
    s: &'a [u8],
    i: usize,
}

impl Scanner<'_> {
    fn ws(&mut self) {
        while self.i < self.s.len() && matches!(self.s[self.i], b' ' | b'\t' | b'\n' | b'\r') {
            self.i += 1;
        }
    }

    fn eat(&mut self, c: u8) -> Option<()> {
        self.ws();
        (self.s.get(self.i) == Some(&c)).then(|| self.i += 1)
    }

    fn string(&mut self) -> Option<Range<usize>> {
        self.ws();
        let start = self.i;
        if self.s.get(self.i) != Some(&b'"') {
            return None;
        }
        self.i += 1;
        loop {
            match *self.s.get(self.i)? {
                b'"' => {
                    self.i += 1;
                    return Some(start..self.i);
                }
                b'\\' => self.i += 2,
                _ => self.i += 1,
            }
        }
    }

    /// Skips one value; its span. Nesting depth is bounded to keep the stack safe.
    fn value(&mut self, depth: usize) -> Option<Range<usize>> {
        if depth > 128 {
            return None;
        }
        self.ws();
        let start = self.i;
        match *self.s.get(self.i)? {
            b'"' => {
                self.string()?;
            }
            b'{' => {
                self.i += 1;
                if self.eat(b'}').is_none() {
                    loop {
                        self.string()?;
                        self.eat(b':')?;
                        self.value(depth + 1)?;
                        if self.eat(b',').is_none() {
                            self.eat(b'}')?;
                            break;
                        }
                    }
                }
            }
            b'[' => {
                self.i += 1;
                if self.eat(b']').is_none() {
                    loop {
                        self.value(depth + 1)?;
                        if self.eat(b',').is_none() {
                            self.eat(b']')?;
                            break;
                        }
                    }
                }
            }
            _ => {
                while self.i < self.s.len()
                    && !matches!(
                        self.s[self.i],
                        b',' | b'}' | b']' | b' ' | b'\t' | b'\n' | b'\r'
                    )
                {
                    self.i += 1;
                }
                if self.i == start {
                    return None;
                }
            }
        }
        Some(start..self.i)
    }

    /// The members of the object at the cursor: (span from key to value end, key, value span).
    fn members(&mut self) -> Option<Vec<Member>> {
        self.eat(b'{')?;
        let mut out = Vec::new();
        if self.eat(b'}').is_some() {
            return Some(out);
        }
        loop {
            let k = self.string()?;
            let key: String = serde_json::from_slice(&self.s[k.clone()]).ok()?;
            self.eat(b':')?;
            let v = self.value(0)?;
            out.push((k.start..v.end, key, v));
            if self.eat(b',').is_none() {
                self.eat(b'}')?;
                return Some(out);
            }
        }
    }

    /// The span of the value at `path` from the cursor.
    fn find(&mut self, path: &[Seg]) -> Option<Range<usize>> {
        let Some((first, rest)) = path.split_first() else {
            return self.value(0);
        };
        match *first {
            Seg::Key(key) => {
                let members = self.members()?;
                // Like serde_json, the last of duplicate keys wins.
                let (_, _, v) = members.into_iter().rev().find(|(_, k, _)| k == key)?;
                self.i = v.start;
                self.find(rest)
            }
            Seg::Index(n) => {
                self.eat(b'[')?;
                for _ in 0..n {
                    self.value(0)?;
                    self.eat(b',')?;
                }
                self.find(rest)
            }
        }
    }
}

/// Applies `edits` to the JSON text `src`; `None` when a path does not lead to an object.
pub fn apply(src: &[u8], edits: &[Edit]) -> Option<Vec<u8>> {
    let mut spans = Vec::new();
    for e in edits {
        let (path, key) = match e {
            Edit::Set(p, k, _) | Edit::Remove(p, k) => (p, *k),
        };
        let mut sc = Scanner { s: src, i: 0 };
        let obj = sc.find(path)?;
        let mut sc = Scanner {
            s: src,
            i: obj.start,
        };
        let members = sc.members()?;
        let found = members.iter().rposition(|(_, k, _)| k == key);
        match (e, found) {
            (Edit::Set(_, _, value), Some(m)) => spans.push((members[m].2.clone(), value.clone())),
            (Edit::Set(_, _, value), None) => {
                let key_json = serde_json::to_string(key).ok()?;
                let close = obj.end - 1; // the object's '}'
                let sep = if members.is_empty() { "" } else { "," };
                spans.push((close..close, format!("{sep}{key_json}:{value}")));
            }
            (Edit::Remove(..), Some(m)) => {
                // Take the member with the comma that joins it to a neighbour.
                let span = if m + 1 < members.len() {
                    members[m].0.start..members[m + 1].0.start
                } else if m > 0 {
                    members[m - 1].0.end..members[m].0.end
                } else {
                    members[m].0.clone()
                };
                spans.push((span, String::new()));
            }
            (Edit::Remove(..), None) => {}
        }
    }
    Some(text::splice(src, spans))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn untouched_text_stays() {
        let src = br#"{ "a": [ {"min":[0.10000000000000001, 2], "x": "\"}"}, {} ],
  "b" : { "uri": "x.bin", "n": -0.42520490288734436 } }"#;
        let out = apply(
            src,
            &[
                Edit::Set(vec![Seg::Key("a"), Seg::Index(0)], "min", "[1,2]".into()),
                Edit::Set(vec![Seg::Key("a"), Seg::Index(1)], "max", "[3]".into()),
                Edit::Remove(vec![Seg::Key("b")], "uri"),
            ],
        )
        .unwrap();
        let out = String::from_utf8(out).unwrap();
        assert_eq!(
            out,
            r#"{ "a": [ {"min":[1,2], "x": "\"}"}, {"max":[3]} ],
  "b" : { "n": -0.42520490288734436 } }"#
        );
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["a"][1]["max"][0], 3);
    }

    #[test]
    fn remove_last_and_only() {
        let out = apply(
            br#"{"b":{"n":1,"uri":"u"},"c":{"uri":"u"}}"#,
            &[
                Edit::Remove(vec![Seg::Key("b")], "uri"),
                Edit::Remove(vec![Seg::Key("c")], "uri"),
            ],
        )
        .unwrap();
        assert_eq!(out, br#"{"b":{"n":1},"c":{}}"#);
    }

    #[test]
    fn missing_path_and_deep_nesting() {
        assert!(apply(b"{}", &[Edit::Remove(vec![Seg::Key("x")], "y")]).is_none());
        let deep = format!("{}{}", "[".repeat(1000), "]".repeat(1000));
        assert!(apply(deep.as_bytes(), &[Edit::Remove(vec![Seg::Index(0)], "y")]).is_none());
    }
}
