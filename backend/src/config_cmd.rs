//! `swarm config show`: every key that `--set` takes, from the game config (a profile),
//! the learning config (the learning defaults with a method preset's components) and
//! the learned low level's config (`swarm train-lowlevel`), each with its default value, its allowed range or values, and one line of meaning.
//!
//! Nothing here is a second copy of what the configs define:
//! - the keys and defaults are the resolved configs themselves, serialised and walked
//!   (a new field is listed the moment it exists);
//! - the allowed ranges come from the validators: each key is probed with absurd values
//!   through the same `Layers::set` and `build()` path that `--set` takes, and the
//!   `allowed` text of the `OutOfRange` error (or serde's list of enum variants) is
//!   read back;
//! - the meanings are the trailing `# comments` of the shipped TOML documents
//!   (`sim/profiles/paper.toml`, `learn/configs/default.toml`,
//!   `learn/configs/lowlevel.toml`), or the comment lines
//!   directly above a key that has none.

use crate::error::CliError;
use clap::{Args, Subcommand};
use serde::Serialize;
use serde_json::Value;
use swarm_learn::config::{defaults_toml, LearnConfig};
use swarm_learn::lowlevel::LowLevelConfig;
use swarm_sim::config::{GameConfig, BUILTIN_PROFILES};
use swarm_sim::{ConfigError, SimError};

#[derive(Subcommand, Debug)]
pub enum ConfigCommand {
    /// Every key `--set` takes (game and learning config): default, allowed values, meaning.
    Show(ShowArgs),
}

#[derive(Args, Debug)]
pub struct ShowArgs {
    /// Game profile: `paper`, `seed`, or a path to a profile TOML file.
    #[arg(long, default_value = "paper")]
    pub profile: String,
    /// Method preset: its components fill `method.*`, and its timing
    /// `macro_actions.timing`, as `swarm train` resolves them.
    #[arg(long, default_value = "ours")]
    pub method: String,
    /// One JSON object per key: {"key","default","allowed","meaning","config"}.
    #[arg(long)]
    pub json: bool,
}

pub fn run(cmd: ConfigCommand) -> Result<(), CliError> {
    match cmd {
        ConfigCommand::Show(args) => show(args),
    }
}

/// Which of the two configs a key belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Which {
    Game,
    Learn,
    /// The learned low level's (`swarm train-lowlevel`, `swarm eval-lowlevel`).
    Lowlevel,
}

/// One key of the listing (a `--json` line).
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub key: String,
    pub default: Value,
    pub allowed: String,
    pub meaning: String,
    pub config: Which,
}

/// Applies one `key=value` to a config and validates it, as `--set` does.
type Check<'a> = dyn Fn(&str) -> Result<(), ConfigError> + 'a;

fn show(args: ShowArgs) -> Result<(), CliError> {
    let rows = rows(&args.profile, &args.method).map_err(SimError::Config)?;
    if args.json {
        for row in &rows {
            let line = serde_json::to_string(row).map_err(|e| CliError::Runtime(e.to_string()))?;
            println!("{line}");
        }
    } else {
        print!("{}", table(&rows, &args.profile, &args.method));
    }
    Ok(())
}

/// Every key of both configs as `swarm train --profile PROFILE --method METHOD`
/// resolves them, game keys first, each in the order of its config's fields.
pub fn rows(profile: &str, method: &str) -> Result<Vec<Row>, ConfigError> {
    let learn = LearnConfig::load(method, &[])?;
    let learn_check = |a: &str| LearnConfig::load(method, &[a.to_string()]).map(drop);
    // `swarm train` sets the game's timing from the method's before any `--set`.
    let mut game_layers = GameConfig::layers(profile)?;
    game_layers.set(&format!(
        "macro_actions.timing={}",
        learn.method.timing.game_name()
    ))?;
    let game: GameConfig = game_layers.build()?;
    let game_check = |a: &str| {
        let mut layers = game_layers.clone();
        layers.set(a)?;
        layers.build::<GameConfig>().map(drop)
    };
    let lowlevel = LowLevelConfig::load(&[])?;
    let lowlevel_check = |a: &str| LowLevelConfig::load(&[a.to_string()]).map(drop);
    let game_doc = BUILTIN_PROFILES
        .iter()
        .find(|(n, _)| *n == "paper")
        .map_or("", |(_, text)| *text);
    let mut rows = Vec::new();
    for (which, value, check, doc) in [
        (
            Which::Game,
            plain_json(&game),
            &game_check as &Check,
            game_doc,
        ),
        (
            Which::Learn,
            plain_json(&learn),
            &learn_check as &Check,
            defaults_toml(),
        ),
        (
            Which::Lowlevel,
            plain_json(&lowlevel),
            &lowlevel_check as &Check,
            swarm_learn::lowlevel::defaults_toml(),
        ),
    ] {
        let documented = meanings(doc);
        let line = |key: &str| documented.iter().position(|(k, _)| k == key);
        let mut leaves = Vec::new();
        flatten(&value, "", &mut leaves);
        // In the document's order, which follows the config's fields (serde_json's
        // map is sorted by name); a key that the document lacks comes last.
        leaves.sort_by_key(|(key, _)| line(key).unwrap_or(usize::MAX));
        for (key, default) in leaves {
            rows.push(Row {
                allowed: allowed(&key, &default, check),
                meaning: line(&key).map_or_else(String::new, |i| documented[i].1.clone()),
                key,
                default,
                config: which,
            });
        }
    }
    Ok(rows)
}

/// A config as JSON, through its text: `f32` fields then read as their shortest
/// decimal (`0.1`, not the `0.10000000149011612` of a direct conversion to `f64`).
fn plain_json<T: Serialize>(cfg: &T) -> Value {
    serde_json::to_string(cfg)
        .ok()
        .and_then(|text| serde_json::from_str(&text).ok())
        .unwrap_or(Value::Null)
}

/// The leaves of a JSON tree by dotted key; an array is one leaf.
fn flatten(value: &Value, prefix: &str, out: &mut Vec<(String, Value)>) {
    match value {
        Value::Object(map) => {
            for (k, v) in map {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(v, &key, out);
            }
        }
        leaf => out.push((prefix.to_string(), leaf.clone())),
    }
}

/// What the validator said to one probe of a key.
#[derive(Debug, PartialEq)]
enum Outcome {
    /// Accepted.
    Passes,
    /// Out of range for this key: the qualifier of the error's key (`count` for
    /// `key (count)`), and the allowed text.
    Range(Option<String>, String),
    /// Refused for this key by a message (a type error, an unknown variant, a rule).
    Refused(String),
    /// Refused for another key (a bound that depends on this one, say).
    Other,
}

fn probe(key: &str, raw: &str, check: &Check) -> Outcome {
    match check(&format!("{key}={raw}")) {
        Ok(()) => Outcome::Passes,
        Err(ConfigError::OutOfRange {
            key: k, allowed, ..
        }) => {
            if k == key {
                Outcome::Range(None, allowed)
            } else if let Some(q) = k
                .strip_prefix(key)
                .and_then(|r| r.strip_prefix(" ("))
                .and_then(|r| r.strip_suffix(')'))
            {
                Outcome::Range(Some(q.to_string()), allowed)
            } else {
                Outcome::Other
            }
        }
        Err(ConfigError::Invalid { key: k, message })
            if k == key || k.starts_with(&format!("{key}[")) =>
        {
            Outcome::Refused(message)
        }
        Err(_) => Outcome::Other,
    }
}

/// The distinct allowed texts of the outcomes with this qualifier, in probe order.
fn ranges(outcomes: &[Outcome], qualifier: Option<&str>) -> Option<String> {
    let mut found: Vec<&str> = Vec::new();
    for o in outcomes {
        if let Outcome::Range(q, allowed) = o {
            if q.as_deref() == qualifier && !found.contains(&allowed.as_str()) {
                found.push(allowed);
            }
        }
    }
    (!found.is_empty()).then(|| found.join(" and "))
}

const BIG_INT: &str = "4294967295";
const FLOAT_PROBES: [&str; 2] = ["1e30", "-1e30"];
const INT_PROBES: [&str; 3] = [BIG_INT, "-1", "0"];
const STRING_PROBE: &str = "__swarm_probe__";
/// Elements of the too-long array probe.
const LONG_ARRAY: usize = 1000;

/// The allowed values of `key` (whose default is `default`), read from the validator.
fn allowed(key: &str, default: &Value, check: &Check) -> String {
    match default {
        Value::Bool(_) => "true | false".into(),
        Value::Number(n) => {
            let float = n.is_f64();
            let probes: &[&str] = if float { &FLOAT_PROBES } else { &INT_PROBES };
            let outcomes: Vec<Outcome> = probes.iter().map(|p| probe(key, p, check)).collect();
            ranges(&outcomes, None).unwrap_or_else(|| unbounded(float, &outcomes))
        }
        Value::String(_) => {
            if let Outcome::Refused(message) = probe(key, STRING_PROBE, check) {
                if let Some(variants) = variants(&message) {
                    return variants.join(" | ");
                }
            }
            match probe(key, "", check) {
                Outcome::Refused(message) => format!("any string except \"\" ({message})"),
                _ => "any string".into(),
            }
        }
        Value::Array(items) => array_allowed(key, items, check),
        _ => "any value".into(),
    }
}

/// The fallback for a number that no probe put out of range: unsigned when a
/// negative probe fails to deserialise.
fn unbounded(float: bool, outcomes: &[Outcome]) -> String {
    if float {
        "any number".into()
    } else if outcomes.iter().any(|o| matches!(o, Outcome::Refused(_))) {
        "any integer >= 0".into()
    } else {
        "any integer".into()
    }
}

/// An array key: its elements' range (probed as one-element arrays) and its length's
/// (probed with an empty and a very long array).
fn array_allowed(key: &str, items: &[Value], check: &Check) -> String {
    let (probes, fallback): (Vec<String>, &str) = match items.first() {
        Some(Value::Number(n)) if n.is_f64() => (
            FLOAT_PROBES.iter().map(|p| format!("[{p}]")).collect(),
            "any numbers",
        ),
        Some(Value::Number(_)) => (
            INT_PROBES.iter().map(|p| format!("[{p}]")).collect(),
            "any integers",
        ),
        Some(Value::String(_)) => (vec![format!("[\"{STRING_PROBE}\"]")], "any strings"),
        _ => (Vec::new(), "an array"),
    };
    let mut outcomes: Vec<Outcome> = probes.iter().map(|p| probe(key, p, check)).collect();
    let mut long = String::from("[]");
    if let Some(first) = items.first() {
        let one = first.to_string();
        long = format!("[{}]", vec![one.as_str(); LONG_ARRAY].join(", "));
    }
    outcomes.push(probe(key, "[]", check));
    outcomes.push(probe(key, &long, check));
    let mut text = match ranges(&outcomes, None) {
        Some(r) => format!("each in {r}"),
        None => match outcomes.iter().find_map(|o| match o {
            Outcome::Refused(m) => variants(m),
            _ => None,
        }) {
            Some(v) => format!("each {}", v.join(" | ")),
            None => fallback.to_string(),
        },
    };
    let mut qualifiers: Vec<&str> = Vec::new();
    for o in &outcomes {
        if let Outcome::Range(Some(q), _) = o {
            if !qualifiers.contains(&q.as_str()) {
                qualifiers.push(q);
            }
        }
    }
    for q in qualifiers {
        if let Some(r) = ranges(&outcomes, Some(q)) {
            text.push_str(&format!(", {q} in {r}"));
        }
    }
    text
}

/// The variants of serde's "unknown variant `x`, expected one of `a`, `b`" (or
/// "expected `a` or `b`", or "expected `a`"): the backticked names after "expected",
/// as long as only `, ` or ` or ` separates them (toml appends "in `key`" after).
fn variants(message: &str) -> Option<Vec<String>> {
    let rest = message.strip_prefix("unknown variant")?;
    let (_, expected) = rest.split_once("expected ")?;
    let mut rest = expected.strip_prefix("one of ").unwrap_or(expected);
    let mut found = Vec::new();
    while let Some((name, after)) = rest.strip_prefix('`').and_then(|r| r.split_once('`')) {
        found.push(name.to_string());
        match [", ", " or "]
            .iter()
            .find_map(|sep| after.strip_prefix(sep))
        {
            Some(next) => rest = next,
            None => break,
        }
    }
    (!found.is_empty()).then_some(found)
}

/// The meaning of each `key = value` line of a TOML document, by dotted key in the
/// document's order: the line's trailing `# comment`, or else the comment lines
/// directly above it. A small line parser for the shipped documents: one key per
/// line, `[section]` headers, no multi-line values.
fn meanings(doc: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut section = String::new();
    let mut above: Vec<&str> = Vec::new();
    for line in doc.lines() {
        let t = line.trim();
        if t.is_empty() {
            above.clear();
        } else if let Some(comment) = t.strip_prefix('#') {
            above.push(comment.trim());
        } else if t.starts_with('[') {
            let (code, _) = split_comment(t);
            section = code.trim().trim_matches(['[', ']']).trim().to_string();
            above.clear();
        } else {
            let (code, comment) = split_comment(t);
            if let Some((key, _)) = code.split_once('=') {
                let key = key.trim().trim_matches('"');
                let full = if section.is_empty() {
                    key.to_string()
                } else {
                    format!("{section}.{key}")
                };
                let meaning = comment
                    .map(str::trim)
                    .filter(|c| !c.is_empty())
                    .map_or_else(|| above.join(" "), str::to_string);
                out.push((full, meaning));
            }
            above.clear();
        }
    }
    out
}

/// A TOML line split at its first `#` outside a string: the code and the comment.
fn split_comment(line: &str) -> (&str, Option<&str>) {
    let mut quote: Option<char> = None;
    let mut escaped = false;
    for (i, c) in line.char_indices() {
        match quote {
            Some('"') if escaped => escaped = false,
            Some('"') if c == '\\' => escaped = true,
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if c == '"' || c == '\'' => quote = Some(c),
            None if c == '#' => return (&line[..i], Some(&line[i + 1..])),
            None => {}
        }
    }
    (line, None)
}

/// A default as `--set` would write it: strings bare, arrays as TOML arrays.
fn shown(value: &Value) -> String {
    match value {
        Value::String(s) if s.is_empty() => "\"\"".into(),
        Value::String(s) => s.clone(),
        Value::Array(items) => {
            let inner: Vec<String> = items
                .iter()
                .map(|v| match v {
                    Value::String(_) => v.to_string(),
                    other => shown(other),
                })
                .collect();
            format!("[{}]", inner.join(", "))
        }
        other => other.to_string(),
    }
}

/// The human listing: one aligned line per key, grouped by config and section.
fn table(rows: &[Row], profile: &str, method: &str) -> String {
    let defaults: Vec<String> = rows.iter().map(|r| shown(&r.default)).collect();
    let kw = rows.iter().map(|r| r.key.len()).max().unwrap_or(0).max(3);
    let dw = defaults.iter().map(|d| d.len()).max().unwrap_or(0).max(7);
    let aw = rows
        .iter()
        .map(|r| r.allowed.len())
        .max()
        .unwrap_or(0)
        .max(7);
    let header = format!(
        "  {:kw$}  {:dw$}  {:aw$}  MEANING\n",
        "KEY", "DEFAULT", "ALLOWED"
    );
    let mut out = String::new();
    let mut last: Option<(Which, &str)> = None;
    for (row, default) in rows.iter().zip(&defaults) {
        let section = row.key.split('.').next().unwrap_or("");
        if last.map(|(w, _)| w) != Some(row.config) {
            out.push_str(&match row.config {
                Which::Game => format!("game config (profile {profile})\n"),
                Which::Learn => format!("\nlearning config (method {method})\n"),
                Which::Lowlevel => "\nlearned low level (swarm train-lowlevel)\n".to_string(),
            });
            out.push_str(&header);
        }
        if last != Some((row.config, section)) {
            out.push_str(&format!("[{section}]\n"));
        }
        last = Some((row.config, section));
        out.push_str(
            format!(
                "  {:kw$}  {:dw$}  {:aw$}  {}",
                row.key, default, row.allowed, row.meaning
            )
            .trim_end(),
        );
        out.push('\n');
    }
    out.push_str(
        "\nSet any key with `--set key=value`. A range that depends on another key \
         (train.eps_end <= train.eps_start, say) is shown at these defaults. \
         `swarm train` takes macro_actions.timing from method.timing.\n",
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_comment_starts_at_the_first_hash_outside_a_string() {
        assert_eq!(split_comment("a = 1 # one"), ("a = 1 ", Some(" one")));
        assert_eq!(
            split_comment(r#"a = "x # y\" #" # z"#),
            (r#"a = "x # y\" #" "#, Some(" z"))
        );
        assert_eq!(split_comment("a = 'p#q'"), ("a = 'p#q'", None));
    }

    #[test]
    fn a_key_means_its_trailing_comment_or_the_lines_above() {
        let doc = "# file header\n\n[one]\n# the first\n# key\na = 1\nb = \"#\" # the b\n\n# orphan\n\nc = 2\n[two] # t\nd = [1, 2] # d\n";
        let m = meanings(doc);
        let m: Vec<(&str, &str)> = m.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
        assert_eq!(
            m,
            [
                ("one.a", "the first key"),
                ("one.b", "the b"),
                ("one.c", ""),
                ("two.d", "d")
            ]
        );
    }

    #[test]
    fn enum_variants_are_read_from_serde_messages() {
        let v = |m: &str| variants(m).map(|v| v.join(","));
        assert_eq!(
            v("unknown variant `x`, expected one of `a`, `b`, `c`").as_deref(),
            Some("a,b,c")
        );
        assert_eq!(
            v("unknown variant `x`, expected `soft` or `hard`").as_deref(),
            Some("soft,hard")
        );
        assert_eq!(v("unknown variant `x`, expected `a`").as_deref(), Some("a"));
        assert_eq!(
            v("unknown variant `x`, expected `a` or `b`\nin `k`").as_deref(),
            Some("a,b")
        );
        assert_eq!(v("invalid type: string \"x\", expected u32"), None);
    }

    #[test]
    fn every_key_of_both_configs_has_a_range_and_a_meaning() {
        for method in swarm_learn::config::preset_names() {
            for (profile, _) in BUILTIN_PROFILES {
                for row in rows(profile, method).unwrap() {
                    assert!(!row.meaning.is_empty(), "{}: no meaning", row.key);
                    assert!(!row.allowed.is_empty(), "{}: no range", row.key);
                }
            }
        }
    }

    #[test]
    fn learn_keys_are_those_that_swarm_train_sends_to_the_learning_config() {
        // RunSpec::new sends `method.`, `network.` and `train.` keys to LearnConfig and
        // every other key to the game; a new section on either side must follow suit.
        let rows = rows("paper", "ours").unwrap();
        for row in &rows {
            let section = row.key.split('.').next().unwrap();
            let learn = ["method", "network", "train"].contains(&section);
            assert_eq!(learn, row.config == Which::Learn, "{}", row.key);
        }
    }

    #[test]
    fn probes_read_the_validators() {
        let rows = rows("paper", "smarl").unwrap();
        let get = |k: &str| rows.iter().find(|r| r.key == k).unwrap();
        assert_eq!(get("combat.rho_a").allowed, "(0, 10000]");
        assert_eq!(get("combat.k_r").allowed, "[0, 10000]");
        assert_eq!(get("world.episode_steps").allowed, "[1, 1000000]");
        assert_eq!(
            get("expert.reload_escape_min_seen").allowed,
            "any integer >= 0"
        );
        assert_eq!(get("reward.scale").allowed, "[-1000000, 1000000]");
        assert_eq!(get("train.eps_end").allowed, "[0, 1]");
        assert_eq!(get("train.target_update").allowed, "soft | hard");
        assert_eq!(get("perception.obs_reload").allowed, "true | false");
        assert_eq!(
            get("macro_actions.primitive_turns").allowed,
            "each in [-1, 1], count in [1, 32]"
        );
        assert!(get("world.map").allowed.starts_with("any string except"));
        // The preset fills the method and, as in `swarm train`, the game's timing.
        assert_eq!(get("method.mixer").default, "qmix");
        assert_eq!(get("macro_actions.timing").default, "primitive");
        assert_eq!(get("world.dt").default.to_string(), "0.1");
    }

    #[test]
    fn bad_profiles_and_methods_are_refused() {
        assert!(matches!(
            rows("nope", "ours"),
            Err(ConfigError::UnknownProfile(..))
        ));
        assert!(rows("paper", "nope").is_err());
    }
}
