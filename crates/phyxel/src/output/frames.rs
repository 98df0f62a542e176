//! The frames a run writes into a folder: their names, and clearing the
//! ones an earlier run left (the frame writer's and the video's PNG folder).

use std::path::Path;

use anyhow::{Context, Result};

/// Whether `name` is one of the numbered frames phyxel writes:
/// `frame_` then `digits` digits then one of `exts`.
pub(crate) fn is_frame_name(name: &str, digits: usize, exts: &[&str]) -> bool {
    let Some(rest) = name.strip_prefix("frame_") else { return false };
    let Some((num, ext)) = rest.split_once('.') else { return false };
    num.len() == digits && num.bytes().all(|b| b.is_ascii_digit()) && exts.contains(&ext)
}

/// Remove the files of `dir` (not folders, not beyond it) whose names
/// `ours` recognises as written by phyxel.
pub(crate) fn remove_own_frames(dir: &Path, ours: impl Fn(&str) -> bool) -> Result<()> {
    let entries = std::fs::read_dir(dir).with_context(|| format!("cannot read the output folder {}", dir.display()))?;
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(name) = name.to_str() else { continue };
        // a name with a separator could point elsewhere: the index is only trusted for plain names
        if e.file_type().is_ok_and(|t| t.is_file()) && ours(name) {
            std::fs::remove_file(e.path())
                .with_context(|| format!("cannot remove the earlier {}", e.path().display()))?;
        }
    }
    Ok(())
}
