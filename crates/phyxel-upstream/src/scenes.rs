//! The built-in scenes (TOML files in `scenes/`, embedded in the binary),
//! each made for the DPCM preset it names as its `pairing`.

use crate::scene::{Scene, SceneError};

pub const BUILT_IN: &[(&str, &str)] = &[
    ("smoke", include_str!("../scenes/smoke.toml")),
    ("boats", include_str!("../scenes/boats.toml")),
    ("vehicles", include_str!("../scenes/vehicles.toml")),
    ("digger", include_str!("../scenes/digger.toml")),
    ("creature", include_str!("../scenes/creature.toml")),
    ("rain", include_str!("../scenes/rain.toml")),
    ("boats-afloat", include_str!("../scenes/boats-afloat.toml")),
    ("vehicles-sinking", include_str!("../scenes/vehicles-sinking.toml")),
    ("digger-felt", include_str!("../scenes/digger-felt.toml")),
];

pub fn names() -> Vec<&'static str> {
    BUILT_IN.iter().map(|(n, _)| *n).collect()
}

/// A built-in scene by name, or a TOML file (a path, or a name ending in `.toml`).
pub fn resolve(name_or_path: &str) -> Result<Scene, SceneError> {
    let p = std::path::Path::new(name_or_path);
    if phyxel::model::presets::is_path(name_or_path) {
        let text = std::fs::read_to_string(p).map_err(|err| SceneError::Io { path: p.display().to_string(), err })?;
        return Scene::from_toml(&text, &p.display().to_string());
    }
    let (_, text) = BUILT_IN
        .iter()
        .find(|(n, _)| *n == name_or_path)
        .ok_or_else(|| SceneError::Unknown { name: name_or_path.into(), built_in: names().join(", ") })?;
    Scene::from_toml(text, name_or_path)
}
