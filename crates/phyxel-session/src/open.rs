//! Which model and scene a front end opens: a preset by name or path, at
//! the size asked, checked for stability; the scene that drives it.

use anyhow::{bail, Context, Result};
use phyxel::coefficients::{Coefficients, Stability};
use phyxel::model::{presets, Model, Origin};
use phyxel::volume::VolumeCoefficients;

use crate::sources::SourceKind;

/// A model ready to run: the model as loaded (resized if asked), where it
/// came from, its per-step coefficients, and the warning of a forced run.
pub struct Loaded {
    pub model: Model,
    pub origin: Origin,
    /// A coat's coefficients (a volume's layer, for what a coat and a
    /// volume share: calibration, ground, markers).
    pub coef: Coefficients,
    /// A volume's own coefficients (docs/model.md#volumes-the-3d-dpcm).
    pub volume: Option<VolumeCoefficients>,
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
    if model.grid.is_volume() {
        let (v, warning) = checked_volume(&model, &origin, Force::cli(force))?;
        return Ok(Loaded { model, origin, coef: v.layer.clone(), volume: Some(v), warning });
    }
    let (coef, warning) = checked(&model, &origin, Force::cli(force))?;
    Ok(Loaded { model, origin, coef, volume: None, warning })
}

/// Whether a front end runs an unstable model anyway, and how its user says so.
#[derive(Debug, Clone, Copy)]
pub struct Force {
    pub given: bool,
    /// The option that forces it, as the refusal names it (`None`: this front end cannot).
    pub how: Option<&'static str>,
}

impl Force {
    /// The command line's `--force`.
    pub fn cli(given: bool) -> Force {
        Force { given, how: Some("--force") }
    }

    /// Python's `force=True`.
    pub fn python(given: bool) -> Force {
        Force { given, how: Some("force=True") }
    }

    /// Refused, with no way to force it here (the app's loading of a file).
    pub fn never() -> Force {
        Force { given: false, how: None }
    }
}

/// The one stability rule of every front end: `model`'s coefficients,
/// refused when unstable unless forced, then with the warning to show
/// (docs/model.md#stability).
pub fn checked(model: &Model, origin: &Origin, force: Force) -> Result<(Coefficients, Option<String>)> {
    let coef = Coefficients::new(model, origin)?;
    let warning = refused_unless_forced(&coef.stability(), origin, force)?;
    Ok((coef, warning))
}

/// The same rule for a volume (its own stability bound).
pub fn checked_volume(model: &Model, origin: &Origin, force: Force) -> Result<(VolumeCoefficients, Option<String>)> {
    let coef = VolumeCoefficients::new(model, origin)?;
    let warning = refused_unless_forced(&coef.stability(), origin, force)?;
    Ok((coef, warning))
}

/// Refuse an unstable model unless forced; the warning of a forced one.
fn refused_unless_forced(stab: &Stability, origin: &Origin, force: Force) -> Result<Option<String>> {
    if stab.is_stable() {
        return Ok(None);
    }
    match (force.given, force.how) {
        (true, how) => Ok(Some(format!("{} — running anyway ({})", stab.refusal(), how.unwrap_or("forced")))),
        (false, Some(how)) => bail!("{origin}: {} (pass {how} to run it anyway)", stab.refusal()),
        (false, None) => bail!("{origin}: {}", stab.refusal()),
    }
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
/// the one the preset is made for, else the preset's own paths; none for a
/// model that has none of these (it runs without markers). A preset naming
/// a scene that does not resolve is refused here, before a step.
pub fn source_for(file: Option<SourceKind>, scene: Option<&str>, model: &Model) -> Result<Option<SourceKind>> {
    let named: Vec<SourceKind> = file.or_else(|| scene.map(SourceKind::upstream)).into_iter().collect();
    let from_model = named.is_empty();
    // the rule every front end starts by (SourceKind::at_start)
    let kind = SourceKind::at_start(model, named).pop();
    if let (true, Some(SourceKind::Upstream { scene: name, .. })) = (from_model, &kind) {
        phyxel_upstream::scenes::resolve(name)
            .with_context(|| format!("preset {}: `upstream = \"{name}\"`", model.name))?;
    }
    Ok(kind)
}
