//! The GPU backend and the renderer in constant memory, in a process of
//! their own (the resident size is the whole process's, so no other test
//! may run beside them; the two tests here take turns through a lock).

use std::sync::Mutex;

use phyxel_gpu::selftest::memory;
use phyxel_gpu::{AdapterChoice, Gpu};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn gpu() -> Option<std::sync::Arc<Gpu>> {
    match Gpu::new(AdapterChoice::Any) {
        Ok(g) => Some(g),
        Err(e) if std::env::var("PHYXEL_REQUIRE_GPU").is_ok_and(|v| v == "1") => panic!("PHYXEL_REQUIRE_GPU=1 but {e}"),
        Err(e) => {
            eprintln!("NOTICE: the memory test is skipped: {e}");
            None
        }
    }
}

/// A render of any length runs in constant memory, in every mode (see
/// `memory::long_render_is_constant` for what once grew).
#[test]
fn a_long_render_runs_in_constant_memory() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some(g) = gpu() else { return };
    eprintln!("{}", memory::long_render_is_constant(&g).unwrap_or_else(|e| panic!("{e}")));
}

/// A long run on the GPU backend runs in constant memory.
#[test]
fn a_long_gpu_run_runs_in_constant_memory() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some(g) = gpu() else { return };
    eprintln!("{}", memory::long_run_is_constant(&g).unwrap_or_else(|e| panic!("{e}")));
}
