//! Syntax and type errors of a config, as one line naming the key.
//!
//! The key is exact by construction: `serde_path_to_error` records the
//! path serde was at when the error happened (`experiment[2].eta`), and
//! the TOML parser gives the line and column. A missing required key is
//! named itself, with the table it is missing from.

use super::error::ConfigError;
use serde::de::DeserializeOwned;

/// Parses TOML text into `T`.
pub(super) fn parse<T: DeserializeOwned>(text: &str) -> Result<T, ConfigError> {
    let de = toml::Deserializer::parse(text).map_err(|e| one_line(text, "", &e))?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = path_text(e.path());
        one_line(text, &path, e.inner())
    })
}

/// Reads `T` from a TOML tree, which has no text to point into.
pub(super) fn from_value<T: DeserializeOwned>(tree: toml::Value) -> Result<T, ConfigError> {
    serde_path_to_error::deserialize(tree).map_err(|e| {
        let path = path_text(e.path());
        one_line("", &path, e.inner())
    })
}

/// `experiment[2].eta`; empty for the top level.
fn path_text(p: &serde_path_to_error::Path) -> String {
    let s = p.to_string();
    if s == "." { String::new() } else { s }
}

/// The name of a missing required key, from serde's own message for it.
fn missing_key(message: &str) -> Option<&str> {
    message
        .strip_prefix("missing field `")?
        .strip_suffix('`')
        .filter(|k| !k.contains('`'))
}

/// One line: `KEY: line L, column C: what is wrong`, or for a missing key
/// `KEY: required key missing from TABLE (line L)`. The TOML crate's own
/// message quotes the source over several lines; a config error is one.
fn one_line(text: &str, path: &str, e: &toml::de::Error) -> ConfigError {
    let message = e
        .message()
        .trim()
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ");
    let place = e.span().filter(|_| !text.is_empty()).map(|span| {
        let mut at = span.start.min(text.len());
        while !text.is_char_boundary(at) {
            at -= 1;
        }
        let before = &text[..at];
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        let line = before.matches('\n').count() + 1;
        let column = before[line_start..].chars().count() + 1;
        (line, column)
    });
    if let Some(key) = missing_key(&message) {
        // the span is the table's; at the top level it is the whole file
        return ConfigError::Syntax(if path.is_empty() {
            format!("{key}: required key missing from the top level of the config")
        } else {
            let line = place.map_or(String::new(), |(l, _)| format!(" (line {l})"));
            let table = if path.contains(['.', '[']) {
                path.to_string()
            } else {
                format!("[{path}]")
            };
            format!("{path}.{key}: required key missing from {table}{line}")
        });
    }
    let mut message = message;
    if message == "duplicate key"
        && let Some(key) = e
            .span()
            .and_then(|s| text.get(s))
            .filter(|k| !k.contains('\n'))
    {
        // a parse error, before any path: the span is the repeated key
        message = format!("duplicate key `{key}`");
    }
    let place = place.map(|(l, c)| format!("line {l}, column {c}: "));
    let place = place.as_deref().unwrap_or("");
    ConfigError::Syntax(if path.is_empty() {
        format!("{place}{message}")
    } else {
        format!("{path}: {place}{message}")
    })
}

#[cfg(test)]
mod tests {
    use crate::config::Config;
    use crate::config::tests::BASE;

    fn err_of(text: &str) -> String {
        match Config::parse(text) {
            Ok(_) => panic!("accepted:\n{text}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn errors_are_one_line_naming_key_line_and_column() {
        let cases: &[(&str, &str, &[&str])] = &[
            (
                "seed = 1",
                "seed = 1\nspeed = 3",
                &["speed: line 4, column 1: unknown field `speed`"],
            ),
            (
                "eta = 0.1",
                "eta = \"fast\"",
                &["experiment[0].eta: line 12", "a number or a schedule"],
            ),
            (
                "eta = 0.1",
                "eta = { scale = 0.1, offset = 2 }",
                &[
                    "experiment[0].eta.offset: line 12",
                    "unknown field `offset`",
                ],
            ),
            (
                "eta = 0.1",
                "eta = 0.1\ncompressor = { kind = \"top-k\", z = 1 }",
                &["experiment[0].compressor: line 13", "unknown field `z`"],
            ),
            (
                "eta = 0.1",
                "eta = 0.1\ncompressor = { kind = \"zip\" }",
                &[
                    "experiment[0].compressor.kind: line 13",
                    "unknown variant `zip`",
                ],
            ),
            (
                "algorithm = \"dsgd\"",
                "algorithm = \"adam\"",
                &["experiment[0].algorithm: line 11", "unknown variant `adam`"],
            ),
            ("agents = 4", "agents = -4", &["graph.agents: line 8"]),
            (
                "rounds = 10",
                "rounds = 10\nrounds = 11",
                &["line 3, column 1: duplicate key `rounds`"],
            ),
            ("[graph]", "[graph", &["line 6"]),
        ];
        for (from, to, wants) in cases {
            let e = err_of(&BASE.replacen(from, to, 1));
            assert!(!e.contains('\n'), "{to:?}: multi-line message {e:?}");
            for w in *wants {
                assert!(e.contains(w), "{to:?}: {e:?} does not contain {w:?}");
            }
        }
        // a broken header belongs to no table
        let e = err_of(&BASE.replacen("[graph]", "[graph", 1));
        assert!(e.starts_with("line 6, column 7:"), "{e}");
        // the key path counts [[experiment]] tables
        let two = format!(
            "{BASE}\n[[experiment]]\nname = \"b\"\nalgorithm = \"dsgd\"\neta = 0.1\nbogus = 1\n"
        );
        let e = err_of(&two);
        assert!(
            e.starts_with("experiment[1].bogus: line 18, column 1:"),
            "{e}"
        );
        // an error without a position is still one line
        assert!(!err_of("").contains('\n'));
    }

    #[test]
    fn a_missing_required_key_is_named_with_its_table() {
        let cases = [
            (
                "rounds = 10\n",
                "rounds: required key missing from the top level of the config",
            ),
            (
                "seed = 1\n",
                "seed: required key missing from the top level of the config",
            ),
            (
                "kind = \"logistic-nonconvex\"\n",
                "problem.kind: required key missing from [problem] (line 4)",
            ),
            (
                "kind = \"ring\"\n",
                "graph.kind: required key missing from [graph] (line 6)",
            ),
            (
                "name = \"a\"\n",
                "experiment[0].name: required key missing from experiment[0] (line 9)",
            ),
            (
                "algorithm = \"dsgd\"\n",
                "experiment[0].algorithm: required key missing from experiment[0] (line 9)",
            ),
        ];
        for (line, want) in cases {
            assert_eq!(
                err_of(&BASE.replacen(line, "", 1)),
                want,
                "without {line:?}"
            );
        }
        let e = err_of(&BASE.replacen(
            "eta = 0.1",
            "eta = 0.1\ncompressor = { kind = \"top-k\" }",
            1,
        ));
        assert_eq!(
            e,
            "experiment[0].compressor.k: required key missing from experiment[0].compressor (line 13)"
        );
        let e = err_of(&BASE.replacen("eta = 0.1", "eta = { power = -1.0 }", 1));
        assert!(
            e.starts_with("experiment[0].eta.scale: required key missing"),
            "{e}"
        );
        // the top-level [problem] and [graph] tables are required too
        let e = err_of("rounds = 1\nseed = 1\n[graph]\nkind = \"ring\"\nagents = 3\n");
        assert_eq!(
            e,
            "problem: required key missing from the top level of the config"
        );
    }

    #[test]
    fn a_tree_without_text_still_names_the_key() {
        let mut tree: toml::Value = toml::from_str(BASE).unwrap();
        tree["experiment"][0]["eta"] = toml::Value::String("x".into());
        let e = Config::from_value(tree).unwrap_err().to_string();
        assert!(e.starts_with("experiment[0].eta: invalid type"), "{e}");
    }
}
