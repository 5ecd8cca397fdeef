//! Field paths such as `faults[0].loss`: parsed once, then used to set a
//! value in a scenario's serde JSON form. Working on the JSON value (not on
//! the Rust types) means a field another part of the code adds later can be
//! swept without a change here.

use alloc::string::{String, ToString};
use alloc::vec::Vec;

use serde_json::Value;

/// One step of a path: a table key or an array index.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Step {
    /// `.name` (or the leading `name`).
    Key(String),
    /// `[index]`.
    Index(usize),
}

/// A parsed field path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldPath {
    text: String,
    steps: Vec<Step>,
}

impl FieldPath {
    /// Parses `name(.name | [index])*`; `None` if the text is not of that shape.
    pub fn parse(text: &str) -> Option<FieldPath> {
        let mut steps = Vec::new();
        let mut rest = text;
        let mut first = true;
        while !rest.is_empty() {
            if let Some(after) = rest.strip_prefix('[') {
                let end = after.find(']')?;
                let index = after[..end].parse().ok()?;
                steps.push(Step::Index(index));
                rest = &after[end + 1..];
            } else {
                let body = if first { rest } else { rest.strip_prefix('.')? };
                let end = body.find(['.', '[']).unwrap_or(body.len());
                let key = &body[..end];
                if key.is_empty() || !key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                    return None;
                }
                steps.push(Step::Key(key.to_string()));
                rest = &body[end..];
            }
            first = false;
        }
        if steps.is_empty() { None } else { Some(FieldPath { text: text.to_string(), steps }) }
    }

    /// The path as written.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// The value at this path in `root`, if the field exists.
    pub fn get<'a>(&self, root: &'a Value) -> Option<&'a Value> {
        self.steps.iter().try_fold(root, |node, step| match step {
            Step::Key(key) => node.as_object()?.get(key),
            Step::Index(index) => node.as_array()?.get(*index),
        })
    }

    /// Replaces the value at this path; false (and `root` unchanged) if the
    /// field does not exist.
    pub fn set(&self, root: &mut Value, value: Value) -> bool {
        let slot = self.steps.iter().try_fold(root, |node, step| match step {
            Step::Key(key) => node.as_object_mut()?.get_mut(key),
            Step::Index(index) => node.as_array_mut()?.get_mut(*index),
        });
        match slot {
            Some(slot) => {
                *slot = value;
                true
            }
            None => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn paths_parse_into_keys_and_indices_or_are_refused() {
        let cases: &[(&str, Option<&[Step]>)] = &[
            ("seed", Some(&[Step::Key(String::new())])),
            ("faults[0].loss", Some(&[Step::Key(String::new()), Step::Index(0), Step::Key(String::new())])),
            ("", None),
            ("faults[", None),
            ("faults[x]", None),
            ("a..b", None),
            (".a", None),
            ("a b", None),
        ];
        for (text, expected) in cases {
            let parsed = FieldPath::parse(text);
            match expected {
                None => assert!(parsed.is_none(), "{text} should be refused"),
                Some(shape) => {
                    let steps = parsed.unwrap_or_else(|| panic!("{text} should parse")).steps;
                    assert_eq!(steps.len(), shape.len(), "{text}");
                    for (got, want) in steps.iter().zip(shape.iter()) {
                        assert_eq!(core::mem::discriminant(got), core::mem::discriminant(want), "{text}");
                    }
                }
            }
        }
    }

    #[test]
    fn set_replaces_an_existing_field_only() {
        let mut root = json!({"seed": 1, "faults": [{"loss": 0.1}]});
        let loss = FieldPath::parse("faults[0].loss").expect("path");
        assert!(loss.set(&mut root, json!(0.4)));
        assert_eq!(loss.get(&root), Some(&json!(0.4)));
        for missing in ["faults[1].loss", "faults[0].gain", "seed.x", "wind"] {
            let before = root.clone();
            assert!(!FieldPath::parse(missing).expect("path").set(&mut root, json!(1)), "{missing}");
            assert_eq!(root, before);
        }
    }
}
