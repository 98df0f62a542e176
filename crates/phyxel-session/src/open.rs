//! Which model and scene a front end opens: a preset by name or path, at
//! the size asked, checked for stability; the scene that drives it.

use anyhow::{bail, Context, Result};
use phyxel::model::{presets, Coefficients, Model, Origin};

use crate::sources::SourceKind;

/// A model ready to run: the model as loaded (resized if asked), where it
/// came from, its per-step coefficients, and the warning of a forced run.
pub struct Loaded {
    pub model: Model,
    pub origin: Origin,
    pub coef: Coefficients,
    /// Set when an unstable model runs because `force` was given.
    pub warning: Option<String>,
}

/// A preset (a built-in's name or a TOML path) at `grid` if given, with its
/// coefficients; refused when unstable unless `force` (then with a warning).
pub fn load(preset: &str, grid: Option<[usize; 2]>, force: bool) -> Result<Loaded> {
    let (mut model, origin) = presets::resolve(preset)?;
    if let Some([w, h]) = grid {
        model = model.resized(w, h);
        // the limits on a side hold on every path (a TOML grid is checked as it loads)
        let sides = phyxel::model::GRID_SIDES;
        if ![w, h].iter().all(|s| sides.contains(s)) {
            bail!("{origin} with --grid {w}x{h}: each side must be {} to {} phyxels", sides.start(), sides.end());
        }
    }
    let coef = Coefficients::new(&model, &origin)?;
    let stab = coef.stability();
    let mut warning = None;
    if !stab.is_stable() {
        if force {
            warning = Some(format!("{} — running anyway (--force)", stab.refusal()));
        } else {
            bail!("{}: {} (pass --force to run it anyway)", origin, stab.refusal());
        }
    }
    Ok(Loaded { model, origin, coef, warning })
}

/// The preset a command runs: the one asked for, else the upstream scene's
/// pairing, else [`presets::DEFAULT`].
pub fn preset_for(asked: Option<&str>, scene: Option<&phyxel_upstream::Scene>) -> String {
    match (asked, scene) {
        (Some(p), _) => p.to_string(),
        (None, Some(s)) => s.pairing.clone().unwrap_or_else(|| presets::DEFAULT.into()),
        (None, None) => presets::DEFAULT.into(),
    }
}

/// What a headless command (`run`, `render`) opens: the preset asked for,
/// else the pairing of the upstream scene asked for, else the default,
/// loaded and checked as [`load`] does.
pub fn load_for(preset: Option<&str>, scene: Option<&str>, grid: Option<[usize; 2]>, force: bool) -> Result<Loaded> {
    let asked = scene.map(phyxel_upstream::scenes::resolve).transpose()?;
    load(&preset_for(preset, asked.as_ref()), grid, force)
}

/// The marker source of a headless run: the motion file if one is given,
/// else the upstream scene asked for (by the name it was found under) or
/// the one the preset is made for, else the preset's own paths. A preset
/// naming a scene that does not resolve is refused here, before a step.
pub fn source_for(file: Option<SourceKind>, scene: Option<&str>, model: &Model) -> Result<SourceKind> {
    if let Some(f) = file {
        return Ok(f);
    }
    match (scene, &model.upstream) {
        (Some(name), _) => Ok(SourceKind::Upstream { scene: name.into() }),
        (None, Some(name)) => {
            phyxel_upstream::scenes::resolve(name)
                .with_context(|| format!("preset {}: `upstream = \"{name}\"`", model.name))?;
            Ok(SourceKind::Upstream { scene: name.clone() })
        }
        (None, None) => Ok(SourceKind::Script),
    }
}
