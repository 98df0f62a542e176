//! What the command line's tests share: running the binary, its words, a scratch folder.

use std::path::PathBuf;
use std::process::{Command, Output};

pub fn phyxel(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_phyxel")).args(args).output().expect("run phyxel")
}

/// Everything the command said, stdout then stderr.
pub fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// A fresh, empty folder for one test (`area` says whose).
pub fn scratch(area: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phyxel-{area}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}
