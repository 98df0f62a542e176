//! Save and open a scene: the model (calibration included), the sources and
//! the look, in one TOML file.

use std::path::Path;

use phyxel::model::{Model, Origin};
use serde::{Deserialize, Serialize};

use crate::state::{LookSettings, StrokeSettings};
use phyxel::pacing::Pacing;
use phyxel_session::{OutputSpec, SourceKind};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// The preset the model started from (shown in the library).
    pub preset: String,
    /// The session's pacing; files written before it was one read as well
    /// (`"real-time"`, `{ times = k }`, `"as-fast-as-possible"`).
    #[serde(deserialize_with = "pacing_or_speed")]
    pub speed: Pacing,
    #[serde(default)]
    #[serde(alias = "gesture")]
    pub stroke: StrokeSettings,
    #[serde(default)]
    pub look: LookSettings,
    /// Sources started when the scene opens.
    #[serde(default, rename = "source", skip_serializing_if = "Vec::is_empty")]
    pub sources: Vec<SourceKind>,
    /// Live outputs started when the scene opens (docs/output.md#live-output).
    #[serde(default, rename = "output", skip_serializing_if = "Vec::is_empty")]
    pub outputs: Vec<OutputSpec>,
    pub model: Model,
}

/// The pacing as the session writes it, or the app's former speed.
fn pacing_or_speed<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Pacing, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Either {
        Pacing(Pacing),
        Former(Former),
    }
    #[derive(Deserialize)]
    #[serde(rename_all = "kebab-case")]
    enum Former {
        RealTime,
        Times(f64),
        AsFastAsPossible,
    }
    Ok(match Either::deserialize(d)? {
        Either::Pacing(p) => p,
        Either::Former(Former::RealTime) => Pacing::RealTime { speed: 1.0 },
        Either::Former(Former::Times(k)) => Pacing::RealTime { speed: k },
        Either::Former(Former::AsFastAsPossible) => Pacing::AsFastAsPossible,
    })
}

impl SceneFile {
    pub fn save(&self, path: &Path) -> anyhow::Result<()> {
        let text = toml::to_string_pretty(self)?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        std::fs::write(path, text).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))
    }

    /// Read and check a scene: the model is validated like a preset, with
    /// errors that name the file and the key.
    pub fn open(path: &Path) -> anyhow::Result<(SceneFile, Origin)> {
        let text = std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
        let scene: SceneFile =
            toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {}", path.display(), e.message()))?;
        scene.model.validate().map_err(|e| anyhow::anyhow!("{}: model: {e}", path.display()))?;
        let most = phyxel_session::sources::MAX_SOURCES as usize;
        anyhow::ensure!(
            scene.sources.len() <= most,
            "{}: {} sources, more than the {most} a session holds; nothing was opened",
            path.display(),
            scene.sources.len()
        );
        for k in &scene.sources {
            if let SourceKind::Network { spec } = k {
                spec.allow_list().map_err(|e| anyhow::anyhow!("{}: source `{}`: {e}", path.display(), k.describe()))?;
            }
        }
        Ok((scene, Origin::File(path.to_path_buf())))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::AppState;
    use phyxel_session::OutputKind;

    #[test]
    fn a_saved_scene_opens_as_it_was() {
        let mut s = AppState::new("lake-boats").unwrap();
        s.move_grid(0.1, 0.2);
        s.set_param("neighbours.stiffness", 90000.0);
        s.look.colormap = crate::state::Colouring::Map(phyxel::output::ColorMap::Viridis);
        let scene = SceneFile {
            preset: s.preset.clone(),
            speed: Pacing::RealTime { speed: 2.0 },
            stroke: s.stroke,
            look: s.look.clone(),
            sources: vec![SourceKind::upstream("boats"), SourceKind::udp(":9000"), SourceKind::Script],
            outputs: vec![
                OutputSpec { heights: Some([64, 64]), ..OutputSpec::new(OutputKind::Osc("127.0.0.1:9100".into())) },
                OutputSpec { rate: 30.0, ..OutputSpec::new(OutputKind::Shm("phyxel-field".into())) },
            ],
            model: s.model.clone(),
        };
        let dir = std::env::temp_dir().join(format!("phyxel-scene-{}", std::process::id()));
        let path = dir.join("scene.toml");
        scene.save(&path).unwrap();
        let (back, source) = SceneFile::open(&path).unwrap();
        assert_eq!(back, scene);
        // the lake's coast is a built-in map: found though the file is elsewhere
        let c = phyxel::Coefficients::new(&back.model, &source).unwrap();
        assert!(c.fields.mobile.is_some());
        // a broken one says where
        std::fs::write(&path, "preset = 3\n").unwrap();
        assert!(SceneFile::open(&path).unwrap_err().to_string().contains("scene.toml"));
    }

    /// A scene file that names thousands of sources, or an allow list that
    /// is not one, is refused when it opens, before any port is bound.
    #[test]
    fn a_scene_of_thousands_of_sources_or_a_bad_allow_list_is_refused() {
        let s = AppState::new("ripples").unwrap();
        let mut scene = SceneFile {
            preset: s.preset.clone(),
            speed: Pacing::default(),
            stroke: s.stroke,
            look: s.look.clone(),
            sources: vec![SourceKind::udp("127.0.0.1:0"); 3000],
            outputs: Vec::new(),
            model: s.model.clone(),
        };
        let dir = std::env::temp_dir().join(format!("phyxel-scene-many-{}", std::process::id()));
        let path = dir.join("many.toml");
        scene.save(&path).unwrap();
        let e = SceneFile::open(&path).unwrap_err().to_string();
        assert!(e.contains("3000 sources, more than the 255"), "{e}");
        let mut spec = phyxel_io::source::SourceSpec::new(phyxel_io::source::Transport::Osc, "127.0.0.1:0");
        spec.allow = Some(vec!["192.168.10.0/33".into()]);
        scene.sources = vec![SourceKind::Network { spec }];
        scene.save(&path).unwrap();
        let e = SceneFile::open(&path).unwrap_err().to_string();
        assert!(e.contains("many.toml") && e.contains("192.168.10.0/33"), "{e}");
    }

    /// A scene saved before the app's speed was the session's pacing (and the
    /// stroke was called the gesture) opens with the same pace and stroke.
    #[test]
    fn a_scene_with_the_former_speed_opens() {
        let s = AppState::new("ripples").unwrap();
        let now = SceneFile {
            preset: s.preset.clone(),
            speed: Pacing::default(),
            stroke: StrokeSettings { enabled: false, radius: 0.25, depth: 0.1 },
            look: s.look.clone(),
            sources: Vec::new(),
            outputs: Vec::new(),
            model: s.model.clone(),
        };
        // the file as it was written then: `speed` the app's own, the stroke as `[gesture]`
        let text = |speed: &str| {
            let mut t = toml::Table::try_from(&now).unwrap();
            t.insert("speed".into(), toml::from_str::<toml::Table>(&format!("v = {speed}")).unwrap()["v"].clone());
            let stroke = t.remove("stroke").unwrap();
            t.insert("gesture".into(), stroke);
            toml::to_string(&t).unwrap()
        };
        let dir = std::env::temp_dir().join(format!("phyxel-scene-former-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("old.toml");
        for (speed, want) in [
            ("\"real-time\"", Pacing::RealTime { speed: 1.0 }),
            ("{ times = 4.0 }", Pacing::RealTime { speed: 4.0 }),
            ("\"as-fast-as-possible\"", Pacing::AsFastAsPossible),
        ] {
            std::fs::write(&path, text(speed)).unwrap();
            let (scene, _) = SceneFile::open(&path).unwrap_or_else(|e| panic!("{speed}: {e:#}"));
            assert_eq!(scene.speed, want, "{speed}");
            assert_eq!(scene.stroke, now.stroke, "the former [gesture] table");
        }
    }
}
