//! Why a scenario was refused, in two voices: the one line the CLI prints
//! and the JSON view shows, naming the field by its path
//! (`faults[0].at_s: must be at least 0 and at most 5 s, got 7`), and the
//! message the page shows a person, naming it by its label in the form
//! ("Fault 1 · Onset must be between 0 and 5 s, got 7"). Both are made from
//! the same error, which carries the path, the label and the entry's index.

use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;
use core::fmt;

use crate::schema::{field, human_label};

/// The format a scenario is written in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// TOML, the format of the presets and of hand-written files.
    Toml,
    /// JSON, the format of share links and the browser.
    Json,
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Format::Toml => "TOML",
            Format::Json => "JSON",
        })
    }
}

/// The field a refusal is about.
#[derive(Clone, Debug, PartialEq)]
pub struct FieldName {
    /// Dotted path, e.g. `vehicle.mass_kg` or `faults[1].loss`: what the CLI
    /// and the JSON view show.
    pub path: String,
    /// What a person reads, as the editor labels the field: "Fault 2 · Loss f"
    /// (the path itself for a path with no declaration).
    pub label: String,
    /// The first index in the path (1 in `faults[1].loss`, 2 in
    /// `initial.position_m[2]`): which list entry or array element it is in.
    pub index: Option<usize>,
}

impl FieldName {
    /// The name of the field at `path`, its label read from the declared schema.
    pub fn new(path: impl Into<String>) -> FieldName {
        let path = path.into();
        let index = path.split_once('[').and_then(|(_, rest)| rest.split_once(']')?.0.parse().ok());
        FieldName { label: human_label(&path), index, path }
    }
}

impl fmt::Display for FieldName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.path)
    }
}

impl PartialEq<str> for FieldName {
    fn eq(&self, path: &str) -> bool {
        self.path == path
    }
}

impl PartialEq<&str> for FieldName {
    fn eq(&self, path: &&str) -> bool {
        self.path == *path
    }
}

/// Why a scenario was refused.
#[derive(Clone, Debug, PartialEq)]
pub enum ScenarioError {
    /// The text is not valid TOML/JSON, or does not have the scenario's shape
    /// (unknown field, wrong type, missing `duration_s`).
    Syntax {
        /// The format being read.
        format: Format,
        /// Line and column (both from 1) where the reader stopped, when it says.
        at: Option<(usize, usize)>,
        /// The field being read, when the reader knows it.
        field: Option<FieldName>,
        /// What is wrong, one line, as the reader words it.
        problem: String,
    },
    /// A value is out of its allowed range.
    Invalid {
        /// The field.
        field: FieldName,
        /// What the field must be, and what it was.
        problem: String,
    },
    /// No preset has this name.
    UnknownPreset {
        /// The name asked for.
        name: String,
    },
}

impl ScenarioError {
    /// A value of the field at `path` refused for `problem`.
    pub fn invalid(path: impl Into<String>, problem: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid { field: FieldName::new(path), problem: problem.into() }
    }

    /// A text or object the reader refused: at `at` (line, column), in the
    /// field at `path` as serde_path_to_error writes it (`""`, `.` and
    /// segments from `?` on, which it writes for what it cannot name, are
    /// dropped), for the reader's `message`; path and message made one line.
    pub fn syntax(format: Format, at: Option<(usize, usize)>, path: &str, message: &str) -> ScenarioError {
        let known = path.split('?').next().unwrap_or("").trim_end_matches('.');
        // An unknown key is quoted from the input, which may hold a line break.
        let field = (!known.is_empty() && known != ".").then(|| FieldName::new(one_line(known)));
        ScenarioError::Syntax { format, at, field, problem: one_line(message.trim()) }
    }

    /// The field the refusal names, if it names one.
    pub fn field(&self) -> Option<&FieldName> {
        match self {
            ScenarioError::Syntax { field, .. } => field.as_ref(),
            ScenarioError::Invalid { field, .. } => Some(field),
            ScenarioError::UnknownPreset { .. } => None,
        }
    }

    /// The refusal as a person reads it: the field by its label in the form,
    /// the reader's words made plain ("Fault 1 · Rotor must be a whole number
    /// from 1 to 4, got 5"; "The JSON is not valid at line 1, column 2: key
    /// must be a string").
    pub fn human_message(&self) -> String {
        match self {
            ScenarioError::Syntax { format, at, field, problem } => {
                let problem = plain_problem(problem);
                match (field, at) {
                    (Some(field), Some((line, column))) => {
                        format!("{} (line {line}, column {column})", labelled(&field.label, &problem))
                    }
                    (Some(field), None) => labelled(&field.label, &problem),
                    (None, Some((line, column))) => {
                        format!("The {format} is not valid at line {line}, column {column}: {problem}")
                    }
                    (None, None) => format!("The {format} is not valid: {problem}"),
                }
            }
            ScenarioError::Invalid { field, problem } => labelled(&field.label, &plain_problem(problem)),
            ScenarioError::UnknownPreset { .. } => self.to_string(),
        }
    }
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScenarioError::Syntax { format, at, field, problem } => {
                write!(f, "invalid {format}: ")?;
                if let Some((line, column)) = at {
                    write!(f, "line {line}, column {column}: ")?;
                }
                if let Some(field) = field {
                    write!(f, "{field}: ")?;
                }
                f.write_str(problem)
            }
            ScenarioError::Invalid { field, problem } => write!(f, "{field}: {problem}"),
            ScenarioError::UnknownPreset { name } => {
                write!(f, "no preset named `{name}` (available: ")?;
                for (i, preset) in crate::presets::PRESETS.iter().enumerate() {
                    if i > 0 {
                        f.write_str(", ")?;
                    }
                    f.write_str(preset.name)?;
                }
                f.write_str(")")
            }
        }
    }
}

impl core::error::Error for ScenarioError {}

/// `text` with its control characters escaped (`\n`, `\u{1b}`): a parser's
/// message quotes the input (an unknown key), which may hold a line break,
/// and a refusal is one line. The CLI passes its whole error line through it
/// too (a file name may hold a line break).
pub fn one_line(text: &str) -> String {
    text.chars().map(|c| if c.is_control() { c.escape_default().collect() } else { String::from(c) }).collect()
}

/// "Onset must be …", or "Onset: …" for a problem that is not a requirement.
fn labelled(label: &str, problem: &str) -> String {
    if problem.starts_with("must ") { format!("{label} {problem}") } else { format!("{label}: {problem}") }
}

/// A problem in plain words: serde's shape messages as requirements
/// (`invalid type: string "x", expected f64` is `must be a number, got the
/// text "x"`), a bound named by its field given by its value (`at most
/// duration_s (5) s` is `at most 5 s`), and `at least a and at most b` as
/// `between a and b`.
fn plain_problem(problem: &str) -> String {
    let problem = serde_words(problem);
    between(&bounds_by_value(&problem))
}

fn serde_words(problem: &str) -> String {
    fn split_expected(rest: &str) -> Option<(&str, &str)> {
        rest.rsplit_once(", expected ")
    }
    for prefix in ["invalid type: ", "invalid value: "] {
        if let Some((got, want)) = problem.strip_prefix(prefix).and_then(split_expected) {
            return format!("must be {}, got {}", expected_words(want), unexpected_words(got));
        }
    }
    if let Some((count, want)) = problem.strip_prefix("invalid length ").and_then(split_expected) {
        return format!("must be {}, got {count} entries", expected_words(want));
    }
    if let Some((got, want)) = problem.strip_prefix("unknown variant ").and_then(|rest| rest.split_once(", expected "))
    {
        return format!("must be {want}, got {got}");
    }
    problem.to_string()
}

fn expected_words(want: &str) -> String {
    match want {
        "f64" | "f32" => "a number".to_string(),
        "u8" | "u16" | "u32" | "u64" | "usize" => "a whole number".to_string(),
        "bool" => "true or false".to_string(),
        "a sequence" => "a list".to_string(),
        "a map" => "a table".to_string(),
        other if other.starts_with("struct ") => "a table".to_string(),
        other => other.to_string(),
    }
}

fn unexpected_words(got: &str) -> String {
    let quoted = |prefix: &str| got.strip_prefix(prefix).map(|v| v.trim_matches('`').to_string());
    if let Some(text) = got.strip_prefix("string ") {
        return format!("the text {text}");
    }
    quoted("floating point ").or_else(|| quoted("integer ")).or_else(|| quoted("boolean ")).unwrap_or_else(|| match got
    {
        "sequence" => "a list".to_string(),
        "map" => "a table".to_string(),
        other => other.to_string(),
    })
}

/// `duration_s (5)`, `1/control_period_s (100)` and `2 × plant_step_s
/// (0.002)` as the value alone: a person knows the form's fields by label,
/// and the value is what the bound is. Any other field path in the text
/// (a rule's `vehicle.rotor_speed_min_rpm`) is given by its label.
fn bounds_by_value(problem: &str) -> String {
    let words: Vec<&str> = problem.split(' ').collect();
    let mut out: Vec<String> = Vec::with_capacity(words.len());
    let mut i = 0;
    while i < words.len() {
        let word = words[i];
        let bound = word.strip_prefix("1/").unwrap_or(word);
        let value = words.get(i + 1).filter(|next| next.starts_with('(') && next.contains(')'));
        if let (Some(value), Some(_)) = (value, field(bound)) {
            // A factor written before the field (`2 × plant_step_s`) goes too.
            if out.len() >= 2 && out[out.len() - 1] == "×" {
                out.truncate(out.len() - 2);
            }
            let (inner, after) = value[1..].split_once(')').unwrap_or((value, ""));
            out.push(inner.to_string());
            if !after.is_empty() {
                out.push(after.to_string());
            }
            i += 2;
        } else {
            out.push(labelled_path(word));
            i += 1;
        }
    }
    // A trailing `)` pushed separately (`5),`) is joined back to its value.
    let mut text = String::with_capacity(problem.len());
    for (k, word) in out.iter().enumerate() {
        let glued = k > 0 && word.starts_with([',', ';', ')']) && !word.starts_with(") ");
        if k > 0 && !glued {
            text.push(' ');
        }
        text.push_str(word);
    }
    text
}

/// `word` with a field path in it (`(vehicle.rotor_speed_min_rpm`) given by
/// the field's label; a word without `_` or `.` is prose ("seed", "faults").
fn labelled_path(word: &str) -> String {
    let core = word.trim_start_matches('(').trim_end_matches([')', ',', ';', ':']);
    if core.is_empty() || !core.contains(['_', '.']) || field(core).is_none() {
        return word.to_string();
    }
    let start = word.len() - word.trim_start_matches('(').len();
    format!("{}{}{}", &word[..start], human_label(core), &word[start + core.len()..])
}

/// `at least a and at most b` as `between a and b`.
fn between(problem: &str) -> String {
    let Some(start) = problem.find("at least ") else { return problem.to_string() };
    let rest = &problem[start + "at least ".len()..];
    match rest.split_once(" and at most ") {
        Some((low, high)) if !low.contains([',', '(']) => {
            format!("{}between {low} and {high}", &problem[..start])
        }
        _ => problem.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_field_name_carries_its_label_and_its_entry() {
        let name = FieldName::new("faults[1].at_s");
        assert_eq!((name.label.as_str(), name.index), ("Fault 2 · Onset", Some(1)));
        assert_eq!(FieldName::new("duration_s").index, None);
        assert_eq!(FieldName::new("initial.position_m[2]").index, Some(2));
    }

    #[test]
    fn problems_read_plainly() {
        let cases = [
            ("must be at least 0 and at most duration_s (5) s, got 7", "must be between 0 and 5 s, got 7"),
            ("must be at least control_period_s (0.01) s, got 0.005", "must be at least 0.01 s, got 0.005"),
            (
                "must be greater than 0 and at most 1/control_period_s (100) Hz, got 200",
                "must be greater than 0 and at most 100 Hz, got 200",
            ),
            ("invalid type: string \"x\", expected f64", "must be a number, got the text \"x\""),
            ("invalid type: floating point `1.5`, expected a boolean", "must be a boolean, got 1.5"),
            ("invalid length 5, expected an array of 3 numbers", "must be an array of 3 numbers, got 5 entries"),
            (
                "unknown variant `pid`, expected one of `cascade`, `open_loop`",
                "must be one of `cascade`, `open_loop`, got `pid`",
            ),
            ("key must be a string", "key must be a string"),
            (
                "outside the rotor speeds 0 to 9000 rpm (vehicle.rotor_speed_min_rpm to vehicle.rotor_speed_max_rpm);",
                "outside the rotor speeds 0 to 9000 rpm (Lowest rotor speed to Highest rotor speed);",
            ),
            ("the yaw inertia vehicle.inertia_kgm2[2], beyond", "the yaw inertia Moment of inertia · Izz, beyond"),
        ];
        for (problem, plain) in cases {
            assert_eq!(plain_problem(problem), plain, "{problem}");
        }
    }

    /// aela-crowded's TOML with the first `key = …` line of `[section]` (or
    /// `[[section]]`; `""`: the top) set to `key = value`.
    #[cfg(feature = "std")]
    fn edited(section: &str, key: &str, value: &str) -> String {
        let text = crate::preset("aela-crowded").expect("preset").to_toml_string();
        let (mut current, mut done) = ("", false);
        let mut lines = Vec::new();
        for line in text.lines() {
            if line.starts_with('[') {
                current = line.trim_matches(['[', ']']);
            }
            if current == section && !done && line.starts_with(&format!("{key} = ")) {
                lines.push(format!("{key} = {value}"));
                done = true;
            } else {
                lines.push(line.to_string());
            }
        }
        assert!(done, "aela-crowded has no `{key}` in [{section}]");
        lines.join("\n")
    }

    /// Needs `std`: without it the readers say where (line and column), not
    /// which field; a workspace test builds quadftc-sim with it.
    #[cfg(feature = "std")]
    #[test]
    fn every_refusal_names_the_field_by_its_path_and_by_its_label() {
        // (section, key, value, path, index, the message a person reads)
        let cases = [
            (
                "",
                "duration_s",
                "700.0",
                "duration_s",
                None,
                "Duration must be greater than 0 and at most 600 s, got 700",
            ),
            ("", "seed", "1e308", "seed", None, "Noise seed must be a whole number from 0 to 2^64 - 1, got 1e308"),
            (
                "vehicle",
                "mass_kg",
                "\"heavy\"",
                "vehicle.mass_kg",
                None,
                "Mass must be a number, got the text \"heavy\"",
            ),
            (
                "vehicle",
                "gravity_mps2",
                "5e-324",
                "vehicle.gravity_mps2",
                None,
                "Gravity must be greater than 0 and at most 100 m/s² and at least 1.17549435082e-38",
            ),
            ("faults", "at_s", "99.0", "faults[0].at_s", Some(0), "Fault 1 · Onset must be between 0 and 60 s, got 99"),
            ("faults", "rotor", "5", "faults[0].rotor", Some(0), "Fault 1 · Rotor must be 1, 2, 3 or 4, got 5"),
            (
                "faults",
                "rotor",
                "5e-324",
                "faults[0].rotor",
                Some(0),
                "Fault 1 · Rotor must be a whole number from 0 to 255, got 5e-324",
            ),
            ("initial", "position_m", "[0.0, 0.0, -1.0]", "initial.position_m[2]", Some(2), "Initial altitude must be"),
            (
                "world",
                "people",
                "1e10",
                "world.people",
                None,
                "People must be a whole number from 0 to 4294967295, got 10000000000",
            ),
            ("world", "people", "600", "world.people", None, "People must be between 0 and 500, got 600"),
            (
                "world.camera",
                "rate_hz",
                "1e6",
                "world.camera.rate_hz",
                None,
                "Camera rate must be greater than 0 and at most 100 Hz, got 1000000",
            ),
        ];
        for (section, key, value, path, index, human) in cases {
            let error = crate::Scenario::from_toml_str(&edited(section, key, value)).expect_err(path);
            let field = error.field().unwrap_or_else(|| panic!("{path}: names no field: {error}"));
            assert_eq!((field.path.as_str(), field.index), (path, index), "{error}");
            assert!(error.to_string().contains(&format!("{path}: ")), "the CLI line names the path: {error}");
            assert!(error.human_message().starts_with(human), "{path}: {}", error.human_message());
        }
    }

    #[cfg(feature = "std")]
    #[test]
    fn a_json_syntax_error_reads_as_where_and_what() {
        let error = crate::Scenario::from_json_str("{1: 2}").expect_err("not JSON");
        assert_eq!(error.to_string(), "invalid JSON: line 1, column 2: key must be a string");
        assert_eq!(error.human_message(), "The JSON is not valid at line 1, column 2: key must be a string");
    }

    #[test]
    fn unknown_path_segments_are_dropped() {
        let error = ScenarioError::syntax(Format::Json, Some((1, 2)), "?", "key must be a string");
        assert_eq!(error.field(), None);
        assert_eq!(error.to_string(), "invalid JSON: line 1, column 2: key must be a string");
        assert_eq!(error.human_message(), "The JSON is not valid at line 1, column 2: key must be a string");
        let nested = ScenarioError::syntax(Format::Json, None, "world.?", "key must be a string");
        assert_eq!(nested.field().map(|f| f.path.as_str()), Some("world"));
    }
}
