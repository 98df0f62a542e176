//! Save and open a scene: the model (calibration included), the sources and
//! the look, in one TOML file.

use std::path::Path;

use phyxel::model::{Model, Origin};
use serde::{Deserialize, Serialize};

use crate::state::{GestureSettings, LookSettings, Speed};
use phyxel_session::{OutputSpec, SourceKind};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// The preset the model started from (shown in the library).
    pub preset: String,
    pub speed: Speed,
    #[serde(default)]
    pub gesture: GestureSettings,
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
            speed: Speed::Times(2.0),
            gesture: s.gesture,
            look: s.look.clone(),
            sources: vec![SourceKind::Upstream { scene: "boats".into() }, SourceKind::udp(":9000"), SourceKind::Script],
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
}
