//! Grid keys: dotted config keys parsed into parts, and a value set at
//! every place of the base config's TOML tree a key points to.

use toml::Value;

/// One part of a grid key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Seg {
    /// A table key.
    Key(String),
    /// A list element by position: `experiment.2`, `experiment[2]`.
    Index(usize),
    /// Every list element: `experiment.*`, `experiment[*]`.
    All,
    /// The list elements with this `name`: `experiment[CP-SGD-F-C1]`.
    Name(String),
}

impl Seg {
    pub(super) fn short(&self) -> String {
        match self {
            Seg::Key(k) | Seg::Name(k) => k.clone(),
            Seg::Index(i) => i.to_string(),
            Seg::All => "all".into(),
        }
    }
}

pub(super) fn ident_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_' || c == '-'
}

pub(super) fn index_or(s: &str, other: impl FnOnce(String) -> Seg) -> Result<Seg, String> {
    if !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()) {
        s.parse()
            .map(Seg::Index)
            .map_err(|_| format!("index {s} is too large"))
    } else {
        Ok(other(s.to_string()))
    }
}

/// Parses a dotted key: `graph.agents`, `experiment.2.eta`,
/// `experiment.*.compressor`, `experiment[CP-SGD-F-C1].eta`.
pub fn parse_key(key: &str) -> Result<Vec<Seg>, String> {
    let chars: Vec<char> = key.chars().collect();
    let mut segs = Vec::new();
    let mut i = 0;
    loop {
        if chars.get(i) == Some(&'*') {
            segs.push(Seg::All);
            i += 1;
        } else {
            let start = i;
            while chars.get(i).is_some_and(|c| ident_char(*c)) {
                i += 1;
            }
            if i == start {
                return Err(match chars.get(i) {
                    None if segs.is_empty() => "the key is empty".to_string(),
                    None => "the key ends with '.'".to_string(),
                    Some(c) => format!(
                        "expected a key name, '*' or an index at character {} ({c:?}); names are letters, digits, '_' and '-'",
                        i + 1
                    ),
                });
            }
            let word: String = chars[start..i].iter().collect();
            segs.push(index_or(&word, Seg::Key)?);
        }
        while chars.get(i) == Some(&'[') {
            let start = i + 1;
            let Some(len) = chars[start..].iter().position(|c| *c == ']') else {
                return Err(format!("'[' at character {} is never closed", start));
            };
            let inner: String = chars[start..start + len].iter().collect();
            if inner.is_empty() {
                return Err(format!(
                    "empty [] at character {start}: write [N], [*] or [name]"
                ));
            }
            segs.push(if inner == "*" {
                Seg::All
            } else {
                index_or(&inner, Seg::Name)?
            });
            i = start + len + 1;
        }
        match chars.get(i) {
            None => return Ok(segs),
            Some('.') => i += 1,
            Some(c) => {
                return Err(format!(
                    "unexpected {c:?} at character {}; parts are separated by '.'",
                    i + 1
                ));
            }
        }
    }
}

pub(super) fn dotted(path: &[String]) -> String {
    if path.is_empty() {
        "the config".to_string()
    } else {
        path.join(".")
    }
}

pub(super) fn kind_of(v: &Value) -> &'static str {
    match v {
        Value::String(_) => "a string",
        Value::Integer(_) => "an integer",
        Value::Float(_) => "a float",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a date",
        Value::Array(_) => "a list",
        Value::Table(_) => "a table",
    }
}

pub(super) fn element_name(v: &Value) -> Option<&str> {
    v.get("name").and_then(Value::as_str)
}

/// Sets `value` at every place `segs` selects below `node` (`at` is the
/// path of `node`) and appends the paths it set to `set_paths`. A missing
/// table key is added. `keep`, when given, are the names of the elements
/// of this list that may be selected.
pub(super) fn set(
    node: &mut Value,
    segs: &[Seg],
    value: &Value,
    at: &mut Vec<String>,
    keep: Option<&[String]>,
    set_paths: &mut Vec<Vec<String>>,
) -> Result<(), String> {
    let Some((first, rest)) = segs.split_first() else {
        return Ok(());
    };
    let mut place = Place {
        value,
        at,
        set_paths,
    };
    match node {
        Value::Table(t) => place.in_table(t, first, rest, keep),
        Value::Array(a) => place.in_list(a, first, rest, keep),
        other => Err(format!(
            "{} is {}, not a table or a list",
            dotted(place.at),
            kind_of(other)
        )),
    }
}

/// Where [`set`] is, and what it sets.
struct Place<'a> {
    value: &'a Value,
    at: &'a mut Vec<String>,
    set_paths: &'a mut Vec<Vec<String>>,
}

impl Place<'_> {
    /// At key `first` of table `t` (added when missing).
    fn in_table(
        &mut self,
        t: &mut toml::Table,
        first: &Seg,
        rest: &[Seg],
        keep: Option<&[String]>,
    ) -> Result<(), String> {
        let Seg::Key(k) = first else {
            let keys: Vec<&str> = t.keys().map(String::as_str).collect();
            return Err(format!(
                "{} is a table, not a list; its keys are {}",
                dotted(self.at),
                if keys.is_empty() {
                    "none".to_string()
                } else {
                    keys.join(", ")
                }
            ));
        };
        self.at.push(k.clone());
        if rest.is_empty() {
            t.insert(k.clone(), self.value.clone());
            self.set_paths.push(self.at.clone());
        } else {
            if !t.contains_key(k) {
                if !matches!(rest[0], Seg::Key(_)) {
                    return Err(format!("{}: the config has no such list", dotted(self.at)));
                }
                t.insert(k.clone(), Value::Table(toml::Table::new()));
            }
            let keep_below = if self.at.len() == 1 && k == "experiment" {
                keep
            } else {
                None
            };
            let child = t.get_mut(k).expect("present or just added");
            set(child, rest, self.value, self.at, keep_below, self.set_paths)?;
        }
        self.at.pop();
        Ok(())
    }

    /// At the elements of list `a` that `first` selects.
    fn in_list(
        &mut self,
        a: &mut [Value],
        first: &Seg,
        rest: &[Seg],
        keep: Option<&[String]>,
    ) -> Result<(), String> {
        for i in picked(a, first, &dotted(self.at), keep)? {
            self.at.push(i.to_string());
            if rest.is_empty() {
                a[i] = self.value.clone();
                self.set_paths.push(self.at.clone());
            } else {
                set(&mut a[i], rest, self.value, self.at, None, self.set_paths)?;
            }
            self.at.pop();
        }
        Ok(())
    }
}

/// The indexes of the elements of `list` (`a`) that `seg` selects, each
/// among `keep` when given.
fn picked(
    a: &[Value],
    seg: &Seg,
    list: &str,
    keep: Option<&[String]>,
) -> Result<Vec<usize>, String> {
    let kept =
        |v: &Value| keep.is_none_or(|k| element_name(v).is_some_and(|n| k.iter().any(|x| x == n)));
    let not_kept = |i: usize| {
        format!(
            "{list}.{i} ({}) is not among the [sweep] experiments",
            element_name(&a[i]).unwrap_or("unnamed")
        )
    };
    match seg {
        Seg::Index(i) => {
            if *i >= a.len() {
                return Err(if a.is_empty() {
                    format!("{list}.{i}: {list} is an empty list")
                } else {
                    format!(
                        "{list}.{i}: there is no {list} {i}; the config has {} (indexes 0 to {})",
                        a.len(),
                        a.len() - 1
                    )
                });
            }
            if !kept(&a[*i]) {
                return Err(not_kept(*i));
            }
            Ok(vec![*i])
        }
        Seg::All => {
            let all: Vec<usize> = (0..a.len()).filter(|&i| kept(&a[i])).collect();
            if all.is_empty() {
                return Err(format!("{list}.*: {list} is an empty list"));
            }
            Ok(all)
        }
        Seg::Name(n) => {
            let found: Vec<usize> = (0..a.len())
                .filter(|&i| element_name(&a[i]) == Some(n.as_str()))
                .collect();
            if found.is_empty() {
                let names: Vec<&str> = a.iter().filter_map(element_name).collect();
                return Err(format!(
                    "{list}[{n}]: no {list} is named {n:?}; the names are {}",
                    if names.is_empty() {
                        "none".to_string()
                    } else {
                        names.join(", ")
                    }
                ));
            }
            if let Some(&i) = found.iter().find(|&&i| !kept(&a[i])) {
                return Err(not_kept(i));
            }
            Ok(found)
        }
        Seg::Key(k) => Err(format!(
            "{list} is a list, not a table: select its elements with {list}.N, {list}.* or {list}[name], not .{k}"
        )),
    }
}

/// Sets `value` at `segs` in the config tree `root` (the experiment list
/// restricted to the names in `keep`); returns every path it set.
pub fn apply(
    root: &mut Value,
    segs: &[Seg],
    value: &Value,
    keep: Option<&[String]>,
) -> Result<Vec<Vec<String>>, String> {
    let mut out = Vec::new();
    set(root, segs, value, &mut Vec::new(), keep, &mut out)?;
    Ok(out)
}

/// One key of the grid.
#[derive(Debug, Clone)]
pub(super) struct GridKey {
    pub(super) text: String,
    pub(super) segs: Vec<Seg>,
    pub(super) values: Vec<Value>,
    pub(super) short: String,
}

impl GridKey {
    pub(super) fn seed(&self) -> bool {
        self.segs == [Seg::Key("seed".into())]
    }
}

/// A value as text: a string as it is, anything else as TOML.
pub fn value_text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}
