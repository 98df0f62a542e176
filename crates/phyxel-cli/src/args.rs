//! What the subcommands' arguments share: number and size parsers, the
//! frame format, and Ctrl-C.

use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::sync::Arc;

pub fn parse_grid(s: &str) -> Result<[usize; 2], String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("expected WxH, like 1100x1100, got `{s}`"))?;
    let p = |v: &str| v.trim().parse::<usize>().map_err(|_| format!("`{v}` is not a whole number of phyxels"));
    let g = [p(w)?, p(h)?];
    let sides = phyxel::model::GRID_SIDES;
    if !g.iter().all(|s| sides.contains(s)) {
        return Err(format!(
            "each side of a grid must be {} to {} phyxels, got {}x{}",
            sides.start(),
            sides.end(),
            g[0],
            g[1]
        ));
    }
    Ok(g)
}

/// A positive, finite number (seconds, rates): `nan`, `inf`, 0 and negatives are refused.
pub fn positive_number(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v > 0.0 && v.is_finite() => Ok(v),
        Ok(v) => Err(format!("must be a positive, finite number, got {v}")),
        Err(_) => Err(format!("`{s}` is not a number")),
    }
}

/// A finite, non-zero factor (a negative one mirrors).
pub fn scale_factor(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v != 0.0 && v.is_finite() => Ok(v),
        Ok(v) => Err(format!("must be a finite, non-zero factor, got {v}")),
        Err(_) => Err(format!("`{s}` is not a number")),
    }
}

/// Set by Ctrl-C or a termination signal: long commands stop cleanly, files complete.
pub fn stop_flag() -> Arc<AtomicBool> {
    static FLAG: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let f = Arc::new(AtomicBool::new(false));
        let g = f.clone();
        if let Err(e) = ctrlc::set_handler(move || g.store(true, Relaxed)) {
            tracing::warn!("cannot catch Ctrl-C: {e}");
        }
        f
    })
    .clone()
}
