//! A file dialog drawn by egui itself (no system dialog: the same in every
//! window system, and under Xvfb in the screenshot tests): a folder's
//! entries, up and into folders, a name to type, the kinds of file the
//! purpose takes. And the recent files, kept between runs.

use std::path::{Path, PathBuf};

/// What a chosen path is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Purpose {
    OpenScene,
    SaveScene,
    MotionFile,
    Video,
    HeightsFolder,
    MarkersFile,
}

impl Purpose {
    fn title(self) -> &'static str {
        match self {
            Purpose::OpenScene => "Open a scene",
            Purpose::SaveScene => "Save the scene as",
            Purpose::MotionFile => "Play a motion file",
            Purpose::Video => "Record the video to",
            Purpose::HeightsFolder => "Write the heights into the folder",
            Purpose::MarkersFile => "Record the markers to",
        }
    }

    /// The endings it lists (all files when empty), and whether it writes.
    fn kinds(self) -> (&'static [&'static str], bool) {
        match self {
            Purpose::OpenScene => (&["toml"], false),
            Purpose::SaveScene => (&["toml"], true),
            Purpose::MotionFile => (&["gms", "csv", "json"], false),
            Purpose::Video => (&["mp4", "gif", "webm", "mov"], true),
            Purpose::HeightsFolder => (&[], true),
            Purpose::MarkersFile => (&["gms"], true),
        }
    }

    fn folder_only(self) -> bool {
        self == Purpose::HeightsFolder
    }
}

/// One entry of the listed folder.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    pub name: String,
    pub folder: bool,
}

#[derive(Debug, Clone)]
pub struct FileDialog {
    pub purpose: Purpose,
    pub folder: PathBuf,
    /// The file's name as typed or picked.
    pub name: String,
    pub entries: Vec<Entry>,
    pub error: Option<String>,
}

impl FileDialog {
    /// A dialog for `purpose`, in the folder of `current` (a path as a field holds it).
    pub fn new(purpose: Purpose, current: &str) -> FileDialog {
        let p = absolute(Path::new(current));
        let (folder, name) = if purpose.folder_only() || p.is_dir() {
            (p.clone(), String::new())
        } else {
            let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            (p.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from(".")), name)
        };
        // a folder that does not exist yet (out/ before the first recording): its nearest parent that does
        let mut folder = folder;
        while !folder.is_dir() {
            match folder.parent() {
                Some(up) => folder = up.to_path_buf(),
                None => break,
            }
        }
        let mut d = FileDialog { purpose, folder, name, entries: Vec::new(), error: None };
        d.list();
        d
    }

    /// Read the folder: folders first, then the files of the purpose's kinds, by name.
    pub fn list(&mut self) {
        let (kinds, _) = self.purpose.kinds();
        self.entries.clear();
        self.error = None;
        match std::fs::read_dir(&self.folder) {
            Ok(rd) => {
                for e in rd.flatten() {
                    let name = e.file_name().to_string_lossy().into_owned();
                    if name.starts_with('.') {
                        continue;
                    }
                    let folder = e.path().is_dir();
                    let ext = Path::new(&name).extension().map(|x| x.to_string_lossy().to_lowercase());
                    let wanted = kinds.is_empty() || ext.is_some_and(|x| kinds.contains(&x.as_str()));
                    if folder || (wanted && !self.purpose.folder_only()) {
                        self.entries.push(Entry { name, folder });
                    }
                }
                self.entries.sort_by(|a, b| b.folder.cmp(&a.folder).then_with(|| a.name.cmp(&b.name)));
            }
            Err(e) => self.error = Some(format!("cannot list {}: {e}", self.folder.display())),
        }
    }

    pub fn enter(&mut self, name: &str) {
        self.folder = self.folder.join(name);
        self.list();
    }

    pub fn up(&mut self) {
        if let Some(p) = self.folder.parent() {
            self.folder = p.to_path_buf();
            self.list();
        }
    }

    /// The path chosen now, or why it cannot be.
    pub fn chosen(&self) -> Result<PathBuf, String> {
        if self.purpose.folder_only() {
            return Ok(if self.name.trim().is_empty() {
                self.folder.clone()
            } else {
                self.folder.join(self.name.trim())
            });
        }
        let name = self.name.trim();
        if name.is_empty() {
            return Err("type or pick a file name".into());
        }
        let p = self.folder.join(name);
        let (_, writes) = self.purpose.kinds();
        if !writes && !p.is_file() {
            return Err(format!("{} is not a file", p.display()));
        }
        Ok(p)
    }

    /// Draw the dialog; the path once the user confirms, and whether it is
    /// still open.
    pub fn ui(&mut self, ctx: &egui::Context) -> (Option<PathBuf>, bool) {
        let mut open = true;
        let mut chosen = None;
        let mut go = None;
        egui::Window::new(self.purpose.title())
            .collapsible(false)
            .resizable(true)
            .default_size([460.0, 360.0])
            .anchor(egui::Align2::CENTER_CENTER, [0.0, 0.0])
            .open(&mut open)
            .show(ctx, |ui| {
                ui.horizontal(|ui| {
                    if ui.button("⬆ up").clicked() {
                        go = Some(None);
                    }
                    ui.add(egui::Label::new(self.folder.display().to_string()).truncate());
                });
                ui.separator();
                egui::ScrollArea::vertical().max_height(220.0).auto_shrink([false, true]).show(ui, |ui| {
                    for e in &self.entries {
                        // a trailing slash, not an icon glyph the bundled fonts may lack (an empty box)
                        let label = if e.folder { format!("{}/", e.name) } else { e.name.clone() };
                        let r = ui.selectable_label(!e.folder && e.name == self.name, label);
                        if r.clicked() {
                            if e.folder {
                                go = Some(Some(e.name.clone()));
                            } else {
                                self.name = e.name.clone();
                            }
                        }
                        if r.double_clicked() && !e.folder {
                            chosen = self.chosen().ok();
                        }
                    }
                    if self.entries.is_empty() {
                        ui.weak("(nothing here of the kind wanted)");
                    }
                });
                ui.separator();
                let (kinds, writes) = self.purpose.kinds();
                ui.horizontal(|ui| {
                    ui.label(if self.purpose.folder_only() { "new folder (optional)" } else { "name" });
                    let r = ui.add(egui::TextEdit::singleline(&mut self.name).desired_width(240.0));
                    if r.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter)) {
                        chosen = self.chosen().map_err(|e| self.error = Some(e)).ok();
                    }
                });
                if !kinds.is_empty() {
                    ui.small(format!("{}: {}", if writes { "saves as" } else { "lists" }, kinds.join(", ")));
                }
                if let Some(e) = &self.error {
                    ui.colored_label(egui::Color32::from_rgb(230, 90, 80), e);
                }
                ui.horizontal(|ui| {
                    let label = if writes { "Choose" } else { "Open" };
                    if ui.button(label).clicked() {
                        chosen = self.chosen().map_err(|e| self.error = Some(e)).ok();
                    }
                });
            });
        match go {
            Some(Some(name)) => self.enter(&name),
            Some(None) => self.up(),
            None => {}
        }
        let still_open = open && chosen.is_none();
        (chosen, still_open)
    }
}

fn absolute(p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir().map(|d| d.join(p)).unwrap_or_else(|_| p.to_path_buf())
    }
}

/// The scene files opened or saved lately, newest first, kept in
/// `$XDG_CONFIG_HOME/phyxel/recent` (or `~/.config/phyxel/recent`).
#[derive(Debug, Clone, Default)]
pub struct Recent {
    pub list: Vec<PathBuf>,
    file: Option<PathBuf>,
}

impl Recent {
    const KEPT: usize = 10;

    pub fn load() -> Recent {
        let dir = std::env::var_os("XDG_CONFIG_HOME")
            .map(PathBuf::from)
            .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")));
        Recent::at(dir.map(|d| d.join("phyxel").join("recent")))
    }

    /// The list kept in `file` (none: not kept).
    pub fn at(file: Option<PathBuf>) -> Recent {
        let list = file
            .as_ref()
            .and_then(|f| std::fs::read_to_string(f).ok())
            .map(|t| t.lines().filter(|l| !l.trim().is_empty()).map(PathBuf::from).collect())
            .unwrap_or_default();
        Recent { list, file }
    }

    /// `p` was opened or saved: first in the list, kept on disk (a failure to keep it is only logged).
    pub fn add(&mut self, p: &Path) {
        let p = absolute(p);
        self.list.retain(|q| *q != p);
        self.list.insert(0, p);
        self.list.truncate(Self::KEPT);
        if let Some(f) = &self.file {
            let text: String = self.list.iter().map(|p| format!("{}\n", p.display())).collect();
            let written = f.parent().map_or(Ok(()), std::fs::create_dir_all).and_then(|_| std::fs::write(f, text));
            if let Err(e) = written {
                tracing::warn!("cannot keep the recent files in {}: {e}", f.display());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("phyxel-dialog-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join("sub")).unwrap();
        for f in ["a.toml", "b.gms", "c.txt"] {
            std::fs::write(d.join(f), "").unwrap();
        }
        d
    }

    #[test]
    fn the_dialog_lists_folders_then_the_kinds_wanted() {
        let d = tmp("list");
        let mut f = FileDialog::new(Purpose::OpenScene, &d.join("a.toml").display().to_string());
        assert_eq!(f.folder, d);
        assert_eq!(f.name, "a.toml");
        let names: Vec<&str> = f.entries.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(names, ["sub", "a.toml"], "folders first; only scene files");
        assert_eq!(f.chosen().unwrap(), d.join("a.toml"));
        f.name = "missing.toml".into();
        assert!(f.chosen().is_err(), "opening needs a file that is there");
        f.enter("sub");
        assert!(f.entries.is_empty());
        f.up();
        assert_eq!(f.folder, d);
        let mut s = FileDialog::new(Purpose::MarkersFile, &d.join("out/new.gms").display().to_string());
        assert_eq!(s.folder, d, "a folder not made yet opens at its nearest parent");
        s.name = "take.gms".into();
        assert_eq!(s.chosen().unwrap(), d.join("take.gms"), "saving may name a new file");
    }

    #[test]
    fn recent_files_are_kept_newest_first() {
        let d = tmp("recent");
        let file = d.join("cfg/recent");
        let mut r = Recent::at(Some(file.clone()));
        r.add(&d.join("a.toml"));
        r.add(&d.join("b.toml"));
        r.add(&d.join("a.toml"));
        let again = Recent::at(Some(file));
        assert_eq!(again.list, [d.join("a.toml"), d.join("b.toml")]);
    }
}
