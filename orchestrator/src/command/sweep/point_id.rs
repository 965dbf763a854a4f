//! Point ids and the order of points: a grid point is named by its index
//! and the short name and value of every key that varies.

use super::grid::Seg;
use std::fmt::Write as _;
use toml::Value;

/// Longest point id; longer ones are cut and end in a hash.
pub(super) const MAX_ID: usize = 96;

/// A value in a point id: tables as `kind` then `key value` pairs
/// (`top-k-k2`), lists joined by `+`.
pub fn slug(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Array(a) => a.iter().map(slug).collect::<Vec<_>>().join("+"),
        Value::Table(t) => {
            let mut parts = Vec::new();
            if let Some(k) = t.get("kind") {
                parts.push(slug(k));
            }
            for (k, x) in t.iter().filter(|(k, _)| *k != "kind") {
                parts.push(format!("{k}{}", slug(x)));
            }
            parts.join("-")
        }
        other => other.to_string(),
    }
}

pub(super) fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// A point id: the zero-padded index, then `short=value` of every varying
/// key; only `A-Z a-z 0-9 . _ = + -`, and at most [`MAX_ID`] characters.
pub fn point_id(index: usize, width: usize, parts: &[(String, String)]) -> String {
    let mut id = format!("{index:0width$}");
    for (k, v) in parts {
        let _ = write!(id, "-{k}={v}");
    }
    let id: String = id
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._=+-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    if id.len() <= MAX_ID {
        return id;
    }
    format!("{}-{:08x}", &id[..MAX_ID - 9], fnv1a(&id) as u32)
}

/// Short names: the fewest trailing parts of each key that no other key
/// ends with.
pub(super) fn short_names(keys: &[Vec<Seg>]) -> Vec<String> {
    let texts: Vec<Vec<String>> = keys
        .iter()
        .map(|k| k.iter().map(Seg::short).collect())
        .collect();
    texts
        .iter()
        .enumerate()
        .map(|(i, t)| {
            (1..=t.len())
                .map(|n| t[t.len() - n..].join("."))
                .find(|s| {
                    texts.iter().enumerate().all(|(j, u)| {
                        j == i || {
                            let n = s.matches('.').count() + 1;
                            u.len() < n || u[u.len() - n..].join(".") != *s
                        }
                    })
                })
                .unwrap_or_else(|| t.join("."))
        })
        .collect()
}

/// Value index of every key at point `p`: the first key varies slowest.
pub(super) fn choice(p: usize, lens: &[usize]) -> Vec<usize> {
    let mut rem = p;
    let mut c = vec![0; lens.len()];
    for i in (0..lens.len()).rev() {
        c[i] = rem % lens[i];
        rem /= lens[i];
    }
    c
}
