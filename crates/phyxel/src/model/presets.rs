//! Built-in presets, embedded in the binary (the TOML files in `presets/`).

use super::{Model, ModelError, Origin};

/// `(name, TOML text)` of every built-in preset.
pub const BUILT_IN: &[(&str, &str)] = &[
    ("ripples", include_str!("../../presets/ripples.toml")),
    ("lake-boats", include_str!("../../presets/lake-boats.toml")),
    ("smoke-coating", include_str!("../../presets/smoke-coating.toml")),
    ("axis-vs-diagonal", include_str!("../../presets/axis-vs-diagonal.toml")),
    ("oil-painting", include_str!("../../presets/oil-painting.toml")),
    ("loose-soil-tracks", include_str!("../../presets/loose-soil-tracks.toml")),
    ("sandy-terrain", include_str!("../../presets/sandy-terrain.toml")),
    ("terrain-generation", include_str!("../../presets/terrain-generation.toml")),
    ("fossil-soft", include_str!("../../presets/fossil-soft.toml")),
    ("fossil-hard", include_str!("../../presets/fossil-hard.toml")),
    ("quantisation", include_str!("../../presets/quantisation.toml")),
    ("wide-waves", include_str!("../../presets/wide-waves.toml")),
    ("pinscreen", include_str!("../../presets/pinscreen.toml")),
    ("boats-afloat", include_str!("../../presets/boats-afloat.toml")),
    ("vehicles-sinking", include_str!("../../presets/vehicles-sinking.toml")),
    ("digging-resisted", include_str!("../../presets/digging-resisted.toml")),
    ("struck-membrane", include_str!("../../presets/struck-membrane.toml")),
    ("sand-rub", include_str!("../../presets/sand-rub.toml")),
    ("scraped-relief", include_str!("../../presets/scraped-relief.toml")),
    ("scrape-seen-and-heard", include_str!("../../presets/scrape-seen-and-heard.toml")),
    ("bench", include_str!("../../presets/bench.toml")),
];

/// The images the built-in presets' maps name, embedded with them.
const BUILT_IN_MAPS: &[(&str, &[u8])] = &[
    ("maps/lake-coast.png", include_bytes!("../../presets/maps/lake-coast.png")),
    ("maps/ribs.png", include_bytes!("../../presets/maps/ribs.png")),
];

/// A built-in preset's map image, by the path its TOML gives.
pub fn built_in_map(path: &str) -> Option<&'static [u8]> {
    BUILT_IN_MAPS.iter().find(|(p, _)| *p == path).map(|(_, b)| *b)
}

/// The preset a command-line run, render or listen takes when none is
/// named (the app, which `cargo run` opens, shows [`APP_DEFAULT`]).
pub const DEFAULT: &str = "ripples";

/// The scene the app opens on when none is named: what `cargo run` shows.
pub const APP_DEFAULT: &str = "lake-boats";

/// `(name, TOML text)` of every built-in volume (docs/model.md#volumes-the-3d-dpcm):
/// listed with the coats, kept apart from them because the app and the
/// coat's tools (a coat's kernels, its outputs, its sound) take coats only.
pub const VOLUMES: &[(&str, &str)] = &[
    ("carved-clay", include_str!("../../presets/carved-clay.toml")),
    ("jelly", include_str!("../../presets/jelly.toml")),
];

/// A built-in preset by name, a coat or a volume.
pub fn built_in(name: &str) -> Result<Model, ModelError> {
    let (_, text) = BUILT_IN
        .iter()
        .chain(VOLUMES)
        .find(|(n, _)| *n == name)
        .ok_or_else(|| ModelError::UnknownPreset(name.to_string()))?;
    Model::from_toml(text, &Origin::BuiltIn(name.to_string()))
}

/// Whether a name a user gave is a file's path rather than a built-in's
/// name: it ends in `.toml`, holds a path separator, or a file of that name
/// exists (a folder of that name does not count). The one rule for presets and upstream scenes alike.
pub fn is_path(name_or_path: &str) -> bool {
    name_or_path.ends_with(".toml")
        || name_or_path.contains(std::path::MAIN_SEPARATOR)
        || name_or_path.contains('/')
        || std::path::Path::new(name_or_path).is_file()
}

/// A preset by name, or a path to a TOML file (see [`is_path`]).
pub fn resolve(name_or_path: &str) -> Result<(Model, Origin), ModelError> {
    let p = std::path::Path::new(name_or_path);
    if is_path(name_or_path) {
        let m = Model::from_file(p)?;
        Ok((m, Origin::File(p.to_path_buf())))
    } else {
        Ok((built_in(name_or_path)?, Origin::BuiltIn(name_or_path.to_string())))
    }
}
