//! Loading TOML input files with errors that name the file, the field and the reason.
//!
//! Every user-facing input (scenario, gain set, fuzzy configuration, fault plan) goes through
//! [`parse_toml`], so a typo in any of them reads the same way: `file: field `a.b`: reason`.

use serde::de::DeserializeOwned;
use std::fmt;
use std::path::Path;

/// A refused input: which file, which field, and why. Binaries map it to exit code 2.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct ConfigError {
    pub file: String,
    pub field: String,
    pub reason: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}: {}", self.file, self.reason)
        } else {
            write!(f, "{}: field `{}`: {}", self.file, self.field, self.reason)
        }
    }
}

impl ConfigError {
    pub fn new(
        file: impl Into<String>,
        field: impl Into<String>,
        reason: impl Into<String>,
    ) -> Self {
        Self {
            file: file.into(),
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// A field-level validation failure before the file name is known.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("field `{field}`: {reason}")]
pub struct FieldError {
    pub field: String,
    pub reason: String,
}

impl FieldError {
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            reason: reason.into(),
        }
    }

    pub fn in_file(self, file: impl Into<String>) -> ConfigError {
        ConfigError::new(file, self.field, self.reason)
    }

    /// Prefixes the field path, so nested validators can report `plant.torque_limit`.
    pub fn within(mut self, parent: &str) -> Self {
        self.field = if self.field.is_empty() {
            parent.to_string()
        } else {
            format!("{parent}.{}", self.field)
        };
        self
    }
}

/// A value every physical parameter must satisfy: finite and strictly positive.
pub fn require_positive(field: &str, value: f64) -> Result<(), FieldError> {
    if value.is_nan() {
        Err(FieldError::new(
            field,
            "is NaN; it must be a finite number > 0",
        ))
    } else if value.is_infinite() {
        Err(FieldError::new(
            field,
            format!("is {value}; it must be finite and > 0"),
        ))
    } else if value <= 0.0 {
        Err(FieldError::new(
            field,
            format!("is {value}; it must be > 0"),
        ))
    } else {
        Ok(())
    }
}

/// Finite, any sign.
pub fn require_finite(field: &str, value: f64) -> Result<(), FieldError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(FieldError::new(
            field,
            format!("is {value}; it must be a finite number"),
        ))
    }
}

/// Finite and ≥ 0.
pub fn require_non_negative(field: &str, value: f64) -> Result<(), FieldError> {
    require_finite(field, value)?;
    if value < 0.0 {
        return Err(FieldError::new(
            field,
            format!("is {value}; it must be >= 0"),
        ));
    }
    Ok(())
}

/// Parses TOML into `T`, reporting the dotted path of the field that failed.
pub fn parse_toml<T: DeserializeOwned>(file: &str, text: &str) -> Result<T, ConfigError> {
    let deserializer = toml::Deserializer::new(text);
    serde_path_to_error::deserialize(deserializer).map_err(|err| {
        let reason = first_line(err.inner().message());
        let field = exact_field(err.path(), &reason, text);
        // Inside a buffered table serde's span is the enclosing value's (the whole `fault`
        // array for `fault[2].std`); the field's own line, where it is written as a key, is right.
        let line = line_of_field(text, &field)
            .or_else(|| err.inner().span().map(|span| line_of(text, span.start)));
        let location = line
            .map(|line| format!(" (at line {line})"))
            .unwrap_or_default();
        ConfigError::new(file, field, format!("{reason}{location}"))
    })
}

/// Reads and parses a TOML file; a missing or unreadable file is a [`ConfigError`] too.
pub fn load_toml<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|err| ConfigError::new(&file, "", format!("cannot read file: {err}")))?;
    parse_toml(&file, &text)
}

/// The dotted path of the field an error is about.
///
/// serde_path_to_error follows the document down to the innermost value that serde was
/// deserializing when it failed. Inside an internally tagged enum (`kind = "..."`: scenario
/// signals and disturbances, fault-plan entries) serde first buffers the whole table, so the
/// path stops at the table (`fault[0]`) while the message is about one of its keys. This
/// completes the path: with the key the message names (`unknown field `x``, `missing field
/// `x``), or with the one value in that table the message describes (`invalid type: string
/// "soon"`, or `invalid length 1` of an array), when exactly one matches.
fn exact_field(path: &serde_path_to_error::Path, reason: &str, text: &str) -> String {
    let field = path.to_string();
    let field = if field == "." { String::new() } else { field };
    if let Some(key) = key_named(path, reason) {
        return join_field(&field, &format!(".{key}"));
    }
    let Some(clue) = Clue::of(reason) else {
        return field;
    };
    let Some(node) = node_at(path, text) else {
        return field;
    };
    let mut found = Vec::new();
    match (&clue, &node) {
        (Clue::Length(n), toml::Value::Array(a)) if a.len() == *n => return field,
        (_, toml::Value::Table(_) | toml::Value::Array(_)) => {
            clue.find_in(&node, String::new(), &mut found)
        }
        _ => {}
    }
    match found.as_slice() {
        [only] => join_field(&field, only),
        _ => field,
    }
}

/// The key an `unknown field` or `missing field` message names, unless the path ends there.
fn key_named<'r>(path: &serde_path_to_error::Path, reason: &'r str) -> Option<&'r str> {
    let last_key = path.iter().next_back().and_then(|segment| match segment {
        serde_path_to_error::Segment::Map { key } => Some(key.as_str()),
        _ => None,
    });
    ["unknown field `", "missing field `"]
        .iter()
        .find_map(|prefix| backquoted_after(reason, prefix))
        .filter(|key| last_key != Some(*key))
}

/// The value at `path` in the document `text`.
fn node_at(path: &serde_path_to_error::Path, text: &str) -> Option<toml::Value> {
    let mut node = toml::Value::Table(text.parse::<toml::Table>().ok()?);
    for segment in path.iter() {
        let next = match (segment, &node) {
            (serde_path_to_error::Segment::Map { key }, toml::Value::Table(t)) => t.get(key),
            (serde_path_to_error::Segment::Seq { index }, toml::Value::Array(a)) => a.get(*index),
            _ => None,
        };
        node = next?.clone();
    }
    Some(node)
}

/// What a message says of the value it is about.
enum Clue {
    /// serde's description of a scalar (`string "soon"`, `floating point `1.5``).
    Described(String),
    /// An array of this many elements where another length was expected.
    Length(usize),
}

impl Clue {
    fn of(reason: &str) -> Option<Self> {
        if let Some(rest) = reason.strip_prefix("invalid length ") {
            let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
            return digits.parse().ok().map(Clue::Length);
        }
        // An unknown variant of a nested enum (`shape = "sine"`) is the string value naming it.
        let variant = backquoted_after(reason, "unknown variant `")
            .map(|v| serde::de::Unexpected::Str(v).to_string());
        ["invalid type: ", "invalid value: "]
            .iter()
            .find_map(|prefix| reason.strip_prefix(prefix))
            .and_then(|rest| rest.split_once(", expected"))
            .map(|(unexpected, _)| unexpected.to_string())
            .or(variant)
            .map(Clue::Described)
    }

    /// The sub-paths of the values under `node` (not `node` itself) that fit the clue.
    fn find_in(&self, node: &toml::Value, at: String, found: &mut Vec<String>) {
        match self {
            Clue::Described(unexpected) => leaves_described_as(node, unexpected, at, found),
            Clue::Length(n) => arrays_of_length(node, *n, at, found),
        }
    }
}

/// The sub-paths of the arrays of `n` elements under `node`.
fn arrays_of_length(node: &toml::Value, n: usize, at: String, found: &mut Vec<String>) {
    let children: Vec<(String, &toml::Value)> = match node {
        toml::Value::Table(table) => table
            .iter()
            .map(|(k, v)| (format!("{at}.{k}"), v))
            .collect(),
        toml::Value::Array(array) => array
            .iter()
            .enumerate()
            .map(|(i, v)| (format!("{at}[{i}]"), v))
            .collect(),
        _ => return,
    };
    for (path, child) in children {
        if matches!(child, toml::Value::Array(a) if a.len() == n) {
            found.push(path.clone());
        }
        arrays_of_length(child, n, path, found);
    }
}

/// The text between `prefix` and the next backquote.
fn backquoted_after<'a>(reason: &'a str, prefix: &str) -> Option<&'a str> {
    let rest = &reason[reason.find(prefix)? + prefix.len()..];
    rest.split_once('`').map(|(key, _)| key)
}

/// `field` followed by `suffix` (`.key` or `[i]...`), without a leading dot at the top level.
fn join_field(field: &str, suffix: &str) -> String {
    if field.is_empty() {
        suffix.trim_start_matches('.').to_string()
    } else {
        format!("{field}{suffix}")
    }
}

/// The sub-paths of the scalar values under `node` that serde describes as `unexpected`.
fn leaves_described_as(node: &toml::Value, unexpected: &str, at: String, found: &mut Vec<String>) {
    use serde::de::Unexpected;
    let described = match node {
        toml::Value::Table(table) => {
            for (key, value) in table {
                leaves_described_as(value, unexpected, format!("{at}.{key}"), found);
            }
            return;
        }
        toml::Value::Array(array) => {
            for (i, value) in array.iter().enumerate() {
                leaves_described_as(value, unexpected, format!("{at}[{i}]"), found);
            }
            return;
        }
        toml::Value::String(s) => Unexpected::Str(s).to_string(),
        toml::Value::Integer(i) => Unexpected::Signed(*i).to_string(),
        toml::Value::Float(f) => Unexpected::Float(*f).to_string(),
        toml::Value::Boolean(b) => Unexpected::Bool(*b).to_string(),
        toml::Value::Datetime(_) => return,
    };
    if described == unexpected {
        found.push(at);
    }
}

/// A field path's segments: `fault[2].std[1]` is `fault`, `2`, `std`, `1`.
fn field_segments(field: &str) -> Vec<String> {
    field
        .split(['.', '[', ']'])
        .filter(|s| !s.is_empty())
        .map(str::to_string)
        .collect()
}

/// The line of `field` in `text`: of the deepest part of its path written as a table header
/// (`[[fault]]`, the third of them for `fault[2]`) or as a key (`std = ...`) under one. `None`
/// when no part is written so (a dotted or quoted key).
fn line_of_field(text: &str, field: &str) -> Option<usize> {
    let target = field_segments(field);
    let mut seen = std::collections::HashMap::<Vec<String>, usize>::new();
    let mut table: Vec<String> = Vec::new();
    let mut best: Option<(usize, usize)> = None;
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        let path = if let Some(name) = line.strip_prefix("[[").and_then(|l| l.split_once("]]")) {
            let mut path = field_segments(name.0.trim());
            let count = seen.entry(path.clone()).or_insert(0);
            path.push(count.to_string());
            *count += 1;
            table = path.clone();
            path
        } else if let Some(name) = line.strip_prefix('[').and_then(|l| l.split_once(']')) {
            table = field_segments(name.0.trim());
            table.clone()
        } else if let Some((key, _)) = line.split_once('=') {
            let mut path = table.clone();
            path.push(key.trim().to_string());
            path
        } else {
            continue;
        };
        let deeper = best.is_none_or(|(depth, _)| path.len() > depth);
        if !path.is_empty() && target.starts_with(&path) && deeper {
            best = Some((path.len(), n + 1));
        }
    }
    best.map(|(_, line)| line)
}

fn first_line(message: &str) -> String {
    message.lines().next().unwrap_or("").trim().to_string()
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Inner {
        value: f64,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Outer {
        inner: Inner,
    }

    #[test]
    fn wrong_type_names_the_nested_field() {
        let err = parse_toml::<Outer>("f.toml", "[inner]\nvalue = \"x\"\n").unwrap_err();
        assert_eq!(err.file, "f.toml");
        assert_eq!(err.field, "inner.value");
        assert!(err.reason.contains("invalid type"), "{err}");
    }

    #[derive(Debug, Deserialize)]
    #[allow(dead_code)]
    struct Pair {
        inner: PairInner,
    }

    #[derive(Debug, Deserialize)]
    #[allow(dead_code)]
    struct PairInner {
        pair: [f64; 2],
    }

    #[test]
    fn a_field_s_line_is_where_its_key_is_written() {
        let text = "top = 1\n[[entry]]\nkind = \"pulse\"\n\n[[entry]]\nkind = \"pulse\"\n\
                    value = [1.0, 2.0]\n[inner]\npair = { a = 1 }\n";
        assert_eq!(line_of_field(text, "top"), Some(1));
        assert_eq!(line_of_field(text, "entry[0]"), Some(2));
        assert_eq!(line_of_field(text, "entry[1].value[1]"), Some(7));
        assert_eq!(
            line_of_field(text, "entry[1].at_s"),
            Some(5),
            "its table's header"
        );
        assert_eq!(
            line_of_field(text, "inner.pair.a"),
            Some(9),
            "in an inline table"
        );
        assert_eq!(line_of_field(text, "other"), None);
    }

    #[test]
    fn a_wrong_length_names_the_array() {
        let err = parse_toml::<Pair>("f.toml", "[inner]\npair = [1.0]\n").unwrap_err();
        assert_eq!(err.field, "inner.pair");
        assert!(err.reason.starts_with("invalid length 1"), "{err}");
    }

    #[test]
    fn unknown_key_is_named() {
        let err = parse_toml::<Outer>("f.toml", "[inner]\nvalue = 1.0\nvalu = 2.0\n").unwrap_err();
        assert!(err.to_string().contains("valu"), "{err}");
    }

    #[derive(Debug, Deserialize)]
    #[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
    #[allow(dead_code)]
    enum Tagged {
        Pulse { at_s: f64, value: [f64; 2] },
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct List {
        entry: Vec<Tagged>,
    }

    #[test]
    fn errors_inside_tagged_enums_name_the_key() {
        let field = |text: &str| parse_toml::<List>("f.toml", text).unwrap_err().field;
        let entry = "[[entry]]\nkind = \"pulse\"\n";
        assert_eq!(
            field(&format!("{entry}at_s = \"soon\"\nvalue = [1.0, 2.0]\n")),
            "entry[0].at_s"
        );
        assert_eq!(
            field(&format!("{entry}at_s = 1.0\nvalue = [1.0, true]\n")),
            "entry[0].value[1]"
        );
        assert_eq!(
            field(&format!(
                "{entry}at_s = 1.0\nvalue = [1.0, 2.0]\nwidth = 3\n"
            )),
            "entry[0].width"
        );
        assert_eq!(
            field(&format!("{entry}value = [1.0, 2.0]\n")),
            "entry[0].at_s"
        );
        // An array of the wrong length, too short or too long.
        assert_eq!(
            field(&format!("{entry}at_s = 1.0\nvalue = [1.0]\n")),
            "entry[0].value"
        );
        assert_eq!(
            field(&format!("{entry}at_s = 1.0\nvalue = [1.0, 2.0, 3.0]\n")),
            "entry[0].value"
        );
        // Two values fit the description: the path stays at the table.
        assert_eq!(
            field(&format!("{entry}at_s = \"x\"\nvalue = [1.0, \"x\"]\n")),
            "entry[0]"
        );
    }

    #[test]
    fn a_missing_top_level_key_is_named() {
        let err = parse_toml::<Inner>("f.toml", "").unwrap_err();
        assert_eq!(err.field, "value");
        assert!(err.reason.contains("missing field"), "{err}");
    }

    #[test]
    fn integers_are_accepted_for_floats() {
        let outer: Outer = parse_toml("f.toml", "[inner]\nvalue = 455\n").unwrap();
        assert_eq!(outer.inner.value, 455.0);
    }

    #[test]
    fn positivity_refuses_nan_inf_zero_negative() {
        assert!(require_positive("k1", f64::NAN)
            .unwrap_err()
            .reason
            .contains("NaN"));
        assert!(require_positive("k1", f64::INFINITY).is_err());
        assert!(require_positive("k1", 0.0).is_err());
        assert!(require_positive("k1", -1.0).is_err());
        assert!(require_positive("k1", 1e-9).is_ok());
    }
}
