//! Named scenarios shipped with the simulator, kept as commented TOML files
//! under `presets/` so that they read like the files users write.

use crate::scenario::{Scenario, ScenarioError};

/// One named scenario.
#[derive(Clone, Copy, Debug)]
pub struct Preset {
    /// The name used on the command line and in links.
    pub name: &'static str,
    /// The scenario's TOML source.
    pub toml: &'static str,
}

/// Every preset, in the order `quadftc presets` lists them.
pub const PRESETS: &[Preset] = &[
    Preset { name: "hover", toml: include_str!("../presets/hover.toml") },
    Preset { name: "waypoints", toml: include_str!("../presets/waypoints.toml") },
    Preset { name: "helix", toml: include_str!("../presets/helix.toml") },
    Preset { name: "paper-fig5-0pct", toml: include_str!("../presets/paper-fig5-0pct.toml") },
    Preset { name: "paper-fig5-5pct", toml: include_str!("../presets/paper-fig5-5pct.toml") },
    Preset { name: "paper-fig5-10pct", toml: include_str!("../presets/paper-fig5-10pct.toml") },
    Preset { name: "paper-fig6", toml: include_str!("../presets/paper-fig6.toml") },
    Preset { name: "paper-fig7-30pct", toml: include_str!("../presets/paper-fig7-30pct.toml") },
    Preset { name: "paper-fig7-40pct", toml: include_str!("../presets/paper-fig7-40pct.toml") },
    Preset { name: "paper-fig7-50pct", toml: include_str!("../presets/paper-fig7-50pct.toml") },
    Preset { name: "paper-fig8-10ms", toml: include_str!("../presets/paper-fig8-10ms.toml") },
    Preset { name: "paper-fig8-50ms", toml: include_str!("../presets/paper-fig8-50ms.toml") },
    Preset { name: "paper-fig8-100ms", toml: include_str!("../presets/paper-fig8-100ms.toml") },
    Preset { name: "paper-table2", toml: include_str!("../presets/paper-table2.toml") },
    Preset { name: "aela-land", toml: include_str!("../presets/aela-land.toml") },
    Preset { name: "aela-crowded", toml: include_str!("../presets/aela-crowded.toml") },
    Preset { name: "aela-safe-crash", toml: include_str!("../presets/aela-safe-crash.toml") },
    Preset { name: "aela-second-fault", toml: include_str!("../presets/aela-second-fault.toml") },
    Preset { name: "aela-search", toml: include_str!("../presets/aela-search.toml") },
    Preset { name: "aela-nowhere", toml: include_str!("../presets/aela-nowhere.toml") },
    Preset { name: "prop-lost-hover", toml: include_str!("../presets/prop-lost-hover.toml") },
    Preset { name: "aela-prop-lost", toml: include_str!("../presets/aela-prop-lost.toml") },
    Preset { name: "two-adjacent-lost", toml: include_str!("../presets/two-adjacent-lost.toml") },
    Preset { name: "two-opposite-lost", toml: include_str!("../presets/two-opposite-lost.toml") },
    Preset { name: "s500", toml: include_str!("../presets/s500.toml") },
    Preset { name: "x-layout-hover", toml: include_str!("../presets/x-layout-hover.toml") },
    Preset { name: "takeoff", toml: include_str!("../presets/takeoff.toml") },
    Preset { name: "touchdown", toml: include_str!("../presets/touchdown.toml") },
    Preset { name: "free-fall", toml: include_str!("../presets/free-fall.toml") },
    Preset { name: "open-loop-rotor2-loss", toml: include_str!("../presets/open-loop-rotor2-loss.toml") },
    Preset { name: "open-loop-ramped-loss", toml: include_str!("../presets/open-loop-ramped-loss.toml") },
];

/// The preset with this name, parsed and validated.
pub fn preset(name: &str) -> Result<Scenario, ScenarioError> {
    let found = PRESETS.iter().find(|p| p.name == name);
    let preset = found.ok_or_else(|| ScenarioError::UnknownPreset { name: name.into() })?;
    Scenario::from_toml_str(preset.toml)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_is_valid_and_round_trips_through_toml_and_json() {
        for p in PRESETS {
            let scenario = preset(p.name).unwrap_or_else(|e| panic!("preset {}: {e}", p.name));
            assert!(!scenario.description.is_empty(), "preset {} has no description", p.name);
            let toml = scenario.to_toml_string();
            let back =
                Scenario::from_toml_str(&toml).unwrap_or_else(|e| panic!("preset {} as TOML: {e}\n{toml}", p.name));
            assert_eq!(back, scenario, "preset {} changed through TOML", p.name);
            let json = scenario.to_json_string();
            assert_eq!(
                Scenario::from_json_str(&json).expect("json"),
                scenario,
                "preset {} changed through JSON",
                p.name
            );
        }
    }

    #[test]
    fn unknown_preset_lists_the_names() {
        let message = preset("nope").expect_err("no such preset").to_string();
        assert!(message.contains("`nope`") && message.contains("s500"), "{message}");
    }
}
