//! Here so that the workspace's test build (`cargo test --workspace`)
//! builds the Python package's native module too: cargo builds a library for
//! the integration tests beside it, with the features of the whole build. So
//! `scripts/test` installs that one file into its virtual environment, as
//! `maturin develop` would, instead of building every crate under it a
//! second time with other features (docs/performance.md#ci). The pytest
//! suite (`tests/*.py`) tests the package itself.

use std::path::Path;

/// The pure-Python half of the package and its stubs are where the native
/// module is installed beside them.
#[test]
fn the_python_half_of_the_package_is_beside_the_native_module() {
    let package = Path::new(env!("CARGO_MANIFEST_DIR")).join("python/phyxel");
    for file in ["__init__.py", "__init__.pyi", "upstream.py", "upstream.pyi", "py.typed"] {
        assert!(package.join(file).is_file(), "{} is missing", package.join(file).display());
    }
}
