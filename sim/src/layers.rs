//! Layered TOML configuration, shared by every config type of the workspace.
//!
//! A config starts from a complete base document (a profile), then overlays files and
//! `key=value` assignments on the TOML table. An overlay may only name keys that the
//! base has, so a typo is refused with its full dotted path; the result is then
//! deserialised (types checked, with the key's path in the error) and validated
//! (ranges checked) by the target type.

use crate::error::ConfigError;
use serde::de::DeserializeOwned;
use toml::{Table, Value};

/// A config type that checks its own value ranges after deserialisation.
pub trait Validate {
    fn validate(&self) -> Result<(), ConfigError>;
}

/// A TOML document being layered.
#[derive(Clone, Debug)]
pub struct Layers {
    table: Table,
}

impl Layers {
    /// Starts from a complete base document.
    pub fn from_str(text: &str, source_name: &str) -> Result<Self, ConfigError> {
        let table = parse_table(text, source_name)?;
        Ok(Layers { table })
    }

    /// Starts from an existing table (for example a serialised config).
    pub fn from_table(table: Table) -> Self {
        Layers { table }
    }

    /// Overlays a (partial) TOML document: every key must exist in the base.
    pub fn overlay_str(&mut self, text: &str, source_name: &str) -> Result<(), ConfigError> {
        let overlay = parse_table(text, source_name)?;
        merge(&mut self.table, overlay, "")
    }

    /// Overlays a file read from disk.
    pub fn overlay_file(&mut self, path: &std::path::Path) -> Result<(), ConfigError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Io {
            source_name: name.clone(),
            message: e.to_string(),
        })?;
        self.overlay_str(&text, &name)
    }

    /// Applies one `dotted.key=value` assignment. The value is read as a TOML value
    /// (`1.5`, `true`, `"text"`, `[1, 2]`); anything that is not valid TOML is taken as a
    /// plain string, so `--set spawn.mode=grid` works without quotes.
    pub fn set(&mut self, assignment: &str) -> Result<(), ConfigError> {
        let (key, raw) = assignment
            .split_once('=')
            .ok_or_else(|| ConfigError::BadAssignment(assignment.to_string()))?;
        let key = key.trim();
        if key.is_empty() {
            return Err(ConfigError::BadAssignment(assignment.to_string()));
        }
        let raw = raw.trim();
        let value = match toml::from_str::<Table>(&format!("v = {raw}")) {
            Ok(mut t) => t.remove("v").unwrap_or(Value::String(raw.to_string())),
            Err(_) => Value::String(raw.to_string()),
        };
        let parts: Vec<&str> = key.split('.').collect();
        let mut node = &mut self.table;
        for (i, part) in parts.iter().enumerate() {
            let path = parts[..=i].join(".");
            let last = i + 1 == parts.len();
            if !node.contains_key(*part) {
                return Err(unknown_key(&path, node));
            }
            let slot = node.get_mut(*part).expect("checked above");
            match (slot, last) {
                (Value::Table(_), true) => {
                    return Err(ConfigError::Invalid {
                        key: path,
                        message: "is a section; set one of its keys".into(),
                    })
                }
                (Value::Table(inner), false) => node = inner,
                (slot, true) => {
                    *slot = coerce(slot, value);
                    return Ok(());
                }
                (_, false) => {
                    return Err(ConfigError::Invalid {
                        key: path,
                        message: "is a value, not a section".into(),
                    })
                }
            }
        }
        Err(ConfigError::BadAssignment(assignment.to_string()))
    }

    /// The current table.
    pub fn table(&self) -> &Table {
        &self.table
    }

    /// Deserialises and validates the layered document.
    pub fn build<T: DeserializeOwned + Validate>(&self) -> Result<T, ConfigError> {
        let value = Value::Table(self.table.clone());
        let cfg: T = serde_path_to_error::deserialize(value).map_err(|e| {
            let key = e.path().to_string();
            // The toml crate appends "in `key`" on a line of its own; the key is
            // already named, and errors are one line.
            let inner = e.into_inner().to_string();
            let message = inner
                .lines()
                .map(str::trim)
                .filter(|l| !l.is_empty() && !l.starts_with("in `"))
                .collect::<Vec<_>>()
                .join(" ");
            ConfigError::Invalid { key, message }
        })?;
        cfg.validate()?;
        Ok(cfg)
    }
}

/// An integer given where a float is expected (`--set robot.radius=1`) is widened.
fn coerce(old: &Value, new: Value) -> Value {
    match (old, &new) {
        (Value::Float(_), Value::Integer(i)) => Value::Float(*i as f64),
        _ => new,
    }
}

fn parse_table(text: &str, source_name: &str) -> Result<Table, ConfigError> {
    text.parse::<Table>().map_err(|e| ConfigError::Parse {
        source_name: source_name.to_string(),
        position: toml_position(text, &e),
        message: e.message().trim_end().to_string(),
    })
}

/// The 1-based line and column where a TOML error starts in `text`, if it has a span.
pub fn toml_position(text: &str, e: &toml::de::Error) -> Option<(usize, usize)> {
    e.span().map(|s| line_col(text, s.start))
}

/// The 1-based line and column of byte `offset` in `text`; columns count characters,
/// not bytes. An offset past the end (or inside a character) is taken as far as it
/// goes.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text.as_bytes()[..offset.min(text.len())];
    let line_start = before
        .iter()
        .rposition(|b| *b == b'\n')
        .map_or(0, |i| i + 1);
    let line = 1 + before[..line_start].iter().filter(|b| **b == b'\n').count();
    // Every UTF-8 character has exactly one byte that is not a continuation byte.
    let col = 1 + before[line_start..]
        .iter()
        .filter(|b| (**b & 0xC0) != 0x80)
        .count();
    (line, col)
}

fn unknown_key(path: &str, siblings: &Table) -> ConfigError {
    let known: Vec<&str> = siblings.keys().map(|k| k.as_str()).collect();
    ConfigError::UnknownKey {
        key: path.to_string(),
        hint: format!(" (known here: {})", known.join(", ")),
    }
}

fn merge(base: &mut Table, overlay: Table, prefix: &str) -> Result<(), ConfigError> {
    for (key, value) in overlay {
        let path = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        let Some(slot) = base.get_mut(&key) else {
            return Err(unknown_key(&path, base));
        };
        match (slot, value) {
            (Value::Table(inner), Value::Table(over)) => merge(inner, over, &path)?,
            (slot @ Value::Table(_), _) => {
                let _ = slot;
                return Err(ConfigError::Invalid {
                    key: path,
                    message: "is a section; give a table".into(),
                });
            }
            (slot, value) => *slot = coerce(slot, value),
        }
    }
    Ok(())
}

/// Checks `lo <= value <= hi` (or the exclusive lower bound `lo < value` when
/// `lo_exclusive`), with an error that names the key and the allowed range.
pub fn check_range<T>(
    key: &str,
    value: T,
    lo: T,
    hi: T,
    lo_exclusive: bool,
) -> Result<(), ConfigError>
where
    T: PartialOrd + std::fmt::Display + Copy,
{
    let above = if lo_exclusive {
        value > lo
    } else {
        value >= lo
    };
    // NaN fails both comparisons and is refused.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    let ok = above && !(value > hi);
    if ok && value <= hi {
        Ok(())
    } else {
        let open = if lo_exclusive { "(" } else { "[" };
        Err(ConfigError::OutOfRange {
            key: key.to_string(),
            value: value.to_string(),
            allowed: format!("{open}{lo}, {hi}]"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bad_enum_value_is_one_line_naming_the_choices() {
        let cfg: Result<crate::GameConfig, _> = {
            let mut l = Layers::from_str(crate::config::BUILTIN_PROFILES[0].1, "paper").unwrap();
            l.set("macro_actions.timing=zzz").unwrap();
            l.build()
        };
        let text = cfg.unwrap_err().to_string();
        assert_eq!(text.lines().count(), 1, "{text}");
        assert!(
            text.contains("macro_actions.timing") && text.contains("`primitive`"),
            "{text}"
        );
    }

    #[test]
    fn line_col_counts_lines_and_characters_from_one() {
        let text = "a = 1\nb = \"\u{e9}t\u{e9}\"\n\nc = [\n";
        assert_eq!(line_col(text, 0), (1, 1));
        assert_eq!(line_col(text, 4), (1, 5));
        // The newline itself ends line 1; the next byte starts line 2.
        assert_eq!(line_col(text, 5), (1, 6));
        assert_eq!(line_col(text, 6), (2, 1));
        // `é` is two bytes but one column: the closing quote of "été" is column 9.
        let quote = text.rfind('"').unwrap();
        assert_eq!(line_col(text, quote), (2, 9));
        assert_eq!(line_col(text, text.find('c').unwrap()), (4, 1));
        // Past the end: the position after the last newline.
        assert_eq!(line_col(text, text.len()), (5, 1));
        assert_eq!(line_col(text, text.len() + 10), (5, 1));
        assert_eq!(line_col("", 3), (1, 1));
    }

    #[test]
    fn a_syntax_error_names_its_line_and_column() {
        let text = "[world]\nsteps = 3\nradius = = 2\n";
        let e = Layers::from_str(text, "bad.toml").unwrap_err();
        let ConfigError::Parse { position, .. } = &e else {
            panic!("not a parse error: {e}");
        };
        assert_eq!(*position, Some((3, 10)), "{e}");
        let shown = e.to_string();
        assert!(
            shown.starts_with("bad.toml:3:10: invalid TOML: "),
            "{shown}"
        );
        assert_eq!(shown.lines().count(), 1, "{shown}");
    }
}
