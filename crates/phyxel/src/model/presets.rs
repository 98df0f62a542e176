//! Built-in presets, embedded in the binary (the TOML files in `presets/`).

use super::{Model, ModelError, Source};

/// `(name, TOML text)` of every built-in preset.
pub const BUILT_IN: &[(&str, &str)] = &[
    ("ripples", include_str!("../../presets/ripples.toml")),
    ("tracks", include_str!("../../presets/tracks.toml")),
    ("sand", include_str!("../../presets/sand.toml")),
    ("terrain", include_str!("../../presets/terrain.toml")),
    ("oil-painting", include_str!("../../presets/oil-painting.toml")),
    ("wide-waves", include_str!("../../presets/wide-waves.toml")),
    ("pinscreen", include_str!("../../presets/pinscreen.toml")),
    ("smoke-coating", include_str!("../../presets/smoke-coating.toml")),
    ("bench", include_str!("../../presets/bench.toml")),
];

/// The preset `cargo run` shows.
pub const DEFAULT: &str = "ripples";

/// A built-in preset by name.
pub fn built_in(name: &str) -> Result<Model, ModelError> {
    let (_, text) =
        BUILT_IN.iter().find(|(n, _)| *n == name).ok_or_else(|| ModelError::UnknownPreset(name.to_string()))?;
    Model::from_toml(text, &Source::BuiltIn(name.to_string()))
}

/// A preset by name, or a path to a TOML file (anything with a `/` or ending in `.toml`).
pub fn resolve(name_or_path: &str) -> Result<(Model, Source), ModelError> {
    let p = std::path::Path::new(name_or_path);
    if name_or_path.ends_with(".toml") || name_or_path.contains(std::path::MAIN_SEPARATOR) || p.exists() {
        let m = Model::from_file(p)?;
        Ok((m, Source::File(p.to_path_buf())))
    } else {
        Ok((built_in(name_or_path)?, Source::BuiltIn(name_or_path.to_string())))
    }
}
