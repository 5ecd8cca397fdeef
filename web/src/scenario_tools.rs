//! Scenario conversions for JavaScript: the presets, validation that names the
//! field, TOML and JSON text, and share links. Pure functions over
//! quadftc-sim's one `Scenario` type, callable from the page and the worker.

use quadftc_sim::{PRESETS, Scenario, ScenarioError, preset};
use serde::Serialize;
use wasm_bindgen::prelude::*;

/// A scenario refused, as JavaScript sees it: `{ field, message }`, where
/// `field` is the dotted path (`faults[0].loss`), empty when the error has
/// no single field (a syntax error in pasted text).
#[derive(Serialize)]
struct FieldError {
    field: String,
    message: String,
}

impl FieldError {
    fn from_scenario_error(error: &ScenarioError) -> FieldError {
        match error {
            ScenarioError::Invalid { field, problem } => {
                FieldError { field: field.clone(), message: format!("{field}: {problem}") }
            }
            other => FieldError { field: String::new(), message: other.to_string() },
        }
    }
}

/// Reads a scenario object and validates it. Shape errors (an unknown field,
/// a string where a number belongs) name the field path too.
pub fn scenario_from_js(value: JsValue) -> Result<Scenario, JsValue> {
    parse_scenario_value(value).map_err(|error| error_value(&error))
}

fn parse_scenario_value(value: JsValue) -> Result<Scenario, FieldError> {
    let deserializer = serde_wasm_bindgen::Deserializer::from(value);
    let scenario: Scenario = serde_path_to_error::deserialize(deserializer).map_err(|error| {
        let field = error.path().to_string();
        FieldError { message: format!("{field}: {}", error.inner()), field }
    })?;
    scenario.validate().map_err(|error| FieldError::from_scenario_error(&error))?;
    Ok(scenario)
}

/// A [`ScenarioError`] as a JavaScript `Error` carrying a `field` property.
pub fn js_error(error: ScenarioError) -> JsValue {
    error_value(&FieldError::from_scenario_error(&error))
}

fn error_value(error: &FieldError) -> JsValue {
    let js_error = js_sys::Error::new(&error.message);
    // Setting a plain data property on a fresh Error cannot fail.
    let _ = js_sys::Reflect::set(&js_error, &"field".into(), &error.field.as_str().into());
    js_error.into()
}

/// Converts plain data to a JavaScript value with JSON's conventions
/// (`null` for a missing option, plain objects for maps).
pub fn to_js<T: Serialize>(value: &T) -> Result<JsValue, JsValue> {
    value
        .serialize(&serde_wasm_bindgen::Serializer::json_compatible())
        .map_err(|error| js_sys::Error::new(&error.to_string()).into())
}

/// The built-in scenarios: `[{ name, description }]`.
#[wasm_bindgen]
pub fn preset_list() -> Result<JsValue, JsValue> {
    #[derive(Serialize)]
    struct Entry {
        name: &'static str,
        description: String,
    }
    let mut entries = Vec::with_capacity(PRESETS.len());
    for entry in PRESETS {
        let description = preset(entry.name).map_err(js_error)?.description;
        entries.push(Entry { name: entry.name, description });
    }
    to_js(&entries)
}

/// A built-in scenario, every field written out, as a scenario object.
#[wasm_bindgen]
pub fn preset_scenario(name: &str) -> Result<JsValue, JsValue> {
    to_js(&preset(name).map_err(js_error)?)
}

/// `null` when the scenario object is valid, else `{ field, message }`.
#[wasm_bindgen]
pub fn check_scenario(value: JsValue) -> Result<JsValue, JsValue> {
    match parse_scenario_value(value) {
        Ok(_) => Ok(JsValue::NULL),
        Err(error) => to_js(&error),
    }
}

/// Reads scenario text (`format` is `"toml"` or `"json"`) into a validated
/// scenario object; a refusal is an `Error` with a `field` property.
#[wasm_bindgen]
pub fn parse_scenario_text(text: &str, format: &str) -> Result<JsValue, JsValue> {
    let scenario = match format {
        "toml" => Scenario::from_toml_str(text),
        "json" => Scenario::from_json_str(text),
        other => {
            return Err(js_sys::Error::new(&format!("unknown scenario format `{other}`; use toml or json")).into());
        }
    }
    .map_err(js_error)?;
    to_js(&scenario)
}

/// The scenario object as text in `format` (`"toml"` or `"json"`), every
/// field written out, readable by `quadftc run` unchanged.
#[wasm_bindgen]
pub fn scenario_text(value: JsValue, format: &str) -> Result<String, JsValue> {
    let scenario = scenario_from_js(value)?;
    match format {
        "toml" => Ok(scenario.to_toml_string()),
        "json" => {
            serde_json::to_string_pretty(&scenario).map_err(|error| js_sys::Error::new(&error.to_string()).into())
        }
        other => Err(js_sys::Error::new(&format!("unknown scenario format `{other}`; use toml or json")).into()),
    }
}

/// The share link of a scenario object: `base` (any `#…` dropped), then
/// `#v1.<data>.<check>` (see `quadftc_sim::share_link`), the same link
/// `quadftc link` prints.
#[wasm_bindgen]
pub fn share_link(base: &str, value: JsValue) -> Result<String, JsValue> {
    quadftc_sim::share_link::link(base, &scenario_from_js(value)?)
        .map_err(|error| JsValue::from(js_sys::Error::new(&error.to_string())))
}

/// The scenario of a share link (a whole URL or its fragment), as a scenario
/// object; a broken or altered link is refused with an `Error` whose message
/// names what is wrong.
#[wasm_bindgen]
pub fn decode_share_link(link: &str) -> Result<JsValue, JsValue> {
    let scenario =
        quadftc_sim::share_link::decode(link).map_err(|error| JsValue::from(js_sys::Error::new(&error.to_string())))?;
    to_js(&scenario)
}

/// The longest share link the page opens `[bytes]`, quadftc-sim's
/// `share_link::MAX_LINK_BYTES`: a longer one is refused before it is decoded.
#[wasm_bindgen]
pub fn share_link_max_bytes() -> usize {
    quadftc_sim::share_link::MAX_LINK_BYTES
}
