//! How a field is shown: the rendering method. Its names are the one list
//! the model's `preview.mode`, the CLI's `--mode`, the app's list and the
//! docs read (docs/gpu.md#the-renderer).

use serde::{Deserialize, Serialize};

/// What the pixels show.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum RenderMode {
    /// The deformation through a colour map.
    #[default]
    Colormap,
    /// Normals of the deformation, lit by a movable light.
    Bump,
    /// A lake bed refracted and a sky reflected by the surface (the paper's lake).
    Water,
    /// The grid as a lit 3D surface seen by an orbit camera.
    Displacement,
}

impl RenderMode {
    pub const ALL: [RenderMode; 4] =
        [RenderMode::Colormap, RenderMode::Bump, RenderMode::Water, RenderMode::Displacement];

    pub fn name(self) -> &'static str {
        match self {
            RenderMode::Colormap => "colormap",
            RenderMode::Bump => "bump",
            RenderMode::Water => "water",
            RenderMode::Displacement => "displacement",
        }
    }

    /// What the mode draws, in a few words (progress lines, tooltips).
    pub fn describe(self) -> &'static str {
        match self {
            RenderMode::Colormap => "colour-mapped",
            RenderMode::Bump => "bump-mapped",
            RenderMode::Water => "water",
            RenderMode::Displacement => "displaced-surface",
        }
    }

    pub fn from_name(s: &str) -> Option<RenderMode> {
        RenderMode::ALL.into_iter().find(|m| m.name() == s)
    }

    /// The names, comma-separated (for messages and docs).
    pub fn names() -> String {
        list(RenderMode::ALL.iter().map(|m| m.name()))
    }
}

impl std::fmt::Display for RenderMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for RenderMode {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<RenderMode, UnknownName> {
        RenderMode::from_name(s).ok_or_else(|| UnknownName::new("rendering method", s, RenderMode::names()))
    }
}

/// A name that is not one of a list's.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{given}` is not a {what}: one of {names}")]
pub struct UnknownName {
    pub what: &'static str,
    pub given: String,
    pub names: String,
}

impl UnknownName {
    pub fn new(what: &'static str, given: &str, names: String) -> UnknownName {
        UnknownName { what, given: given.into(), names }
    }
}

pub(crate) fn list<'a>(names: impl Iterator<Item = &'a str>) -> String {
    names.collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::ColorMap;

    #[test]
    fn names_round_trip_through_text_and_serde() {
        for m in RenderMode::ALL {
            assert_eq!(m.name().parse::<RenderMode>().unwrap(), m);
            assert_eq!(serde_json::to_string(&m).unwrap(), format!("\"{}\"", m.name()));
        }
        for c in ColorMap::ALL {
            assert_eq!(c.to_string().parse::<ColorMap>().unwrap(), c);
            assert_eq!(serde_json::to_string(&c).unwrap(), format!("\"{}\"", c.name()));
        }
        let e = "sepia".parse::<ColorMap>().unwrap_err().to_string();
        assert_eq!(e, "`sepia` is not a colour map: one of pinscreen, grey, viridis, magma, diverging");
    }
}

/// How a volume is seen (docs/gpu.md#drawing-a-volume).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum VolumeView {
    /// The material's surface, where the density of its phyxels is ½: carved, bulging, lit.
    #[default]
    Surface,
    /// A channel ray-marched as a lit cloud through the material.
    Raymarch,
    /// An axis-aligned plane through the block, colour-mapped.
    Slice,
}

impl VolumeView {
    pub const ALL: [VolumeView; 3] = [VolumeView::Surface, VolumeView::Raymarch, VolumeView::Slice];

    pub fn name(self) -> &'static str {
        match self {
            VolumeView::Surface => "surface",
            VolumeView::Raymarch => "raymarch",
            VolumeView::Slice => "slice",
        }
    }
}

/// What a volume's picture colours by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum VolumeChannel {
    /// |u − L0|, how far each phyxel moved.
    #[default]
    Magnitude,
    /// One component of u − L0, over ±range.
    X,
    Y,
    Z,
    /// The density of the displaced phyxels (1 in the block at rest).
    Density,
}

impl VolumeChannel {
    pub fn index(self) -> u32 {
        match self {
            VolumeChannel::Magnitude => 0,
            VolumeChannel::X => 1,
            VolumeChannel::Y => 2,
            VolumeChannel::Z => 3,
            VolumeChannel::Density => 4,
        }
    }
}
