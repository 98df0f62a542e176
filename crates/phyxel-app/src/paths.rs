//! Where the app's default files are. The example data ships in the
//! repository's `data/`: found from the folder the app was started in, or
//! else from the checkout it was built from, so that a default path works
//! wherever the user starts the app.

use std::path::{Path, PathBuf};

/// The path of `name` in the example data, as the panels show it.
pub fn data(name: &str) -> String {
    let here = Path::new("data").join(name);
    if here.exists() {
        return here.display().to_string();
    }
    let built = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data").join(name);
    match built.canonicalize() {
        Ok(p) => p.display().to_string(),
        Err(_) => here.display().to_string(),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_example_data_is_found_from_anywhere() {
        let p = super::data("two-markers.csv");
        assert!(std::path::Path::new(&p).exists(), "{p}");
    }
}
