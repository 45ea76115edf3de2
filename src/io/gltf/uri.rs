//! URIs of a glTF document: `data:` URIs decoded, relative file URIs percent-decoded and
//! confined to the asset's folder, file names percent-encoded for the output's own references.

use crate::{Error, Result};
use base64::Engine;
use std::path::{Path, PathBuf};

/// The bytes of a `data:` URI, or `None` for any other URI.
pub(super) fn data_uri(uri: &str) -> Result<Option<Vec<u8>>> {
    let Some(rest) = uri.strip_prefix("data:") else {
        return Ok(None);
    };
    let (_, data) = rest
        .split_once(";base64,")
        .ok_or_else(|| Error::Unsupported("a data: URI that is not base64".into()))?;
    base64::engine::general_purpose::STANDARD
        .decode(data)
        .map(Some)
        .map_err(|e| Error::Format(format!("bad base64 buffer: {e}")))
}

/// Decodes `%XX` escapes of a URI reference.
pub(super) fn percent_decode(uri: &str) -> Option<String> {
    let b = uri.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = std::str::from_utf8(b.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// Percent-encodes a file name for use as a relative URI.
pub(super) fn percent_encode(name: &[u8]) -> String {
    let mut s = String::with_capacity(name.len());
    for &c in name {
        if c.is_ascii_alphanumeric() || b"-._~".contains(&c) {
            s.push(c as char);
        } else {
            s.push_str(&format!("%{c:02X}"));
        }
    }
    s
}

/// Resolves a relative URI against the asset's folder: (relative path, path on disk).
///
/// Only paths that stay inside the folder are allowed — no scheme, no absolute path, no `..`,
/// no symbolic link leading out — so a crafted document cannot make us read (and copy into
/// our output) any other file on the machine.
pub(super) fn resolve_uri(uri: &str, base: Option<&Path>) -> Result<(PathBuf, PathBuf)> {
    let refuse = |why: &str| {
        Err(Error::Invalid(format!(
            "refusing the URI '{uri}': {why}; a glTF may only reference files inside its own folder, or data: URIs"
        )))
    };
    let Some(decoded) = percent_decode(uri) else {
        return refuse("it is not a valid percent-encoded URI");
    };
    let scheme = decoded
        .split_once(':')
        .is_some_and(|(s, _)| !s.is_empty() && !s.contains(['/', '\\']));
    if scheme {
        return refuse("it names a scheme or a drive");
    }
    if decoded.starts_with(['/', '\\']) || decoded.contains('\0') {
        return refuse("it is an absolute path");
    }
    let parts: Vec<&str> = decoded.split(['/', '\\']).collect();
    if parts.contains(&"..") {
        return refuse("it climbs out of the folder with '..'");
    }
    let rel: PathBuf = parts
        .iter()
        .filter(|p| !p.is_empty() && **p != ".")
        .collect();
    let base = base.unwrap_or(Path::new("."));
    let path = base.join(&rel);
    if let (Ok(real), Ok(real_base)) = (path.canonicalize(), base.canonicalize()) {
        if !real.starts_with(&real_base) {
            return refuse("it is a link leading out of the folder");
        }
    }
    Ok((rel, path))
}
