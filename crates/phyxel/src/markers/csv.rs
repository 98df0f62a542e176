//! CSV motion files (docs/sources.md#csv-motion-files): a header line, then
//! one row per marker and time. The header starts `t,id,x,y`; the optional
//! columns `z`, `radius`, `stiffness`, `viscosity` and `flattening` may
//! follow in any order. An empty field takes the default (an empty `z` is a
//! 2D marker). Rows with the same `t` form one frame, and rows must come in
//! time order; a row whose id is empty is a frame with no markers. A marker
//! absent from a frame has vanished. Playback holds the newest frame at or
//! before the time asked.

use std::path::Path;

use super::{Marker, MarkerSource};

#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    #[error("cannot read {path}: {err}")]
    Io { path: String, err: std::io::Error },
    #[error("{path}:{line}: {message}")]
    Parse { path: String, line: usize, message: String },
}

/// A motion file loaded into frames, sorted by time.
#[derive(Debug, Clone, Default)]
pub struct CsvMotion {
    frames: Vec<(f64, Vec<Marker>)>,
    cursor: usize,
}

/// The columns after `t,id,x,y`, each optional.
const OPTIONAL: [&str; 5] = ["z", "radius", "stiffness", "viscosity", "flattening"];

/// The header every file written from a run uses: every column, so that a
/// replay takes exactly what the run used.
pub const FULL_HEADER: &str = "t,id,x,y,z,radius,stiffness,viscosity,flattening";

/// One row of [`FULL_HEADER`] for a marker at time `t`.
pub fn full_row(t: f64, m: &Marker) -> String {
    fn opt<T: std::fmt::Display>(v: Option<T>) -> String {
        v.map(|v| v.to_string()).unwrap_or_default()
    }
    format!(
        "{t},{},{},{},{},{},{},{},{}",
        m.id,
        m.x,
        m.y,
        opt(m.z),
        opt(m.radius),
        opt(m.stiffness),
        opt(m.viscosity),
        opt(m.flattening)
    )
}

/// The row of [`FULL_HEADER`] that says "no markers from `t` on".
pub fn empty_row(t: f64) -> String {
    format!("{t},,,,,,,,")
}

impl CsvMotion {
    pub fn from_file(path: &Path) -> Result<CsvMotion, CsvError> {
        let text =
            std::fs::read_to_string(path).map_err(|err| CsvError::Io { path: path.display().to_string(), err })?;
        CsvMotion::parse(&text, &path.display().to_string())
    }

    /// Parse the text of a motion file; `name` is used in error messages.
    pub fn parse(text: &str, name: &str) -> Result<CsvMotion, CsvError> {
        let err = |line: usize, message: String| CsvError::Parse { path: name.to_string(), line, message };
        let mut lines =
            text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let (hl, header) = lines.next().ok_or_else(|| err(1, "empty file: expected a header `t,id,x,y[,z]`".into()))?;
        let cols: Vec<String> = header.split(',').map(|c| c.trim().to_ascii_lowercase()).collect();
        let bad_header = || {
            err(
                hl + 1,
                format!(
                    "expected the header `t,id,x,y` followed by any of {}, got `{}`",
                    OPTIONAL.join(", "),
                    header.trim()
                ),
            )
        };
        if cols.len() < 4 || cols[..4] != ["t", "id", "x", "y"] {
            return Err(bad_header());
        }
        // where each optional column is, if present (each at most once)
        let mut at = [None; OPTIONAL.len()];
        for (k, c) in cols.iter().enumerate().skip(4) {
            match OPTIONAL.iter().position(|o| o == c) {
                Some(o) if at[o].is_none() => at[o] = Some(k),
                _ => return Err(bad_header()),
            }
        }
        let mut frames: Vec<(f64, Vec<Marker>)> = Vec::new();
        let mut rows = 0usize;
        for (ln, l) in lines {
            let f: Vec<&str> = l.split(',').map(str::trim).collect();
            if f.len() != cols.len() {
                return Err(err(ln + 1, format!("expected {} fields, got {}", cols.len(), f.len())));
            }
            let num = |k: usize| -> Result<f64, CsvError> {
                let v: f64 = f[k]
                    .parse()
                    .map_err(|_| err(ln + 1, format!("`{}` is not a number in column `{}`", f[k], cols[k])))?;
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err(err(ln + 1, format!("column `{}` must be finite, got {v}", cols[k])))
                }
            };
            // an optional column: absent or empty is the default
            let opt = |o: usize| -> Result<Option<f64>, CsvError> {
                match at[o] {
                    Some(k) if !f[k].is_empty() => num(k).map(Some),
                    _ => Ok(None),
                }
            };
            let t = num(0)?;
            if let Some((last, _)) = frames.last() {
                if t < *last {
                    return Err(err(
                        ln + 1,
                        format!("time goes back from {last} to {t}: rows must come in time order"),
                    ));
                }
            }
            if frames.last().is_none_or(|(ft, _)| *ft != t) {
                frames.push((t, Vec::new()));
            }
            if f[1].is_empty() {
                // a frame with no markers
                if f[2..].iter().any(|v| !v.is_empty()) {
                    return Err(err(
                        ln + 1,
                        "a row without an id (an empty frame) must leave every other field empty".into(),
                    ));
                }
                continue;
            }
            let id: u32 =
                f[1].parse().map_err(|_| err(ln + 1, format!("id `{}` is not a non-negative integer", f[1])))?;
            let (x, y) = (num(2)? as f32, num(3)? as f32);
            let positive = |o: usize| -> Result<Option<f64>, CsvError> {
                match opt(o)? {
                    Some(v) if v <= 0.0 => Err(err(ln + 1, format!("column `{}` must be > 0, got {v}", OPTIONAL[o]))),
                    v => Ok(v),
                }
            };
            let non_negative = |o: usize| -> Result<Option<f64>, CsvError> {
                match opt(o)? {
                    Some(v) if v < 0.0 => Err(err(ln + 1, format!("column `{}` must be ≥ 0, got {v}", OPTIONAL[o]))),
                    v => Ok(v),
                }
            };
            let m = Marker {
                id,
                x,
                y,
                z: opt(0)?.map(|z| z as f32),
                radius: positive(1)?.map(|r| r as f32),
                stiffness: non_negative(2)?,
                viscosity: non_negative(3)?,
                flattening: positive(4)?.map(|f| f as f32),
            };
            frames.last_mut().unwrap().1.push(m);
            rows += 1;
        }
        if rows == 0 {
            tracing::warn!("{name}: no marker rows after the header: the run has no markers");
        }
        Ok(CsvMotion { frames, cursor: 0 })
    }

    /// The frames, `(t, markers)`, sorted by time.
    pub fn frames(&self) -> &[(f64, Vec<Marker>)] {
        &self.frames
    }

    pub fn frame_count(&self) -> usize {
        self.frames.len()
    }

    /// Time of the last frame.
    pub fn duration(&self) -> f64 {
        self.frames.last().map_or(0.0, |f| f.0)
    }
}

impl MarkerSource for CsvMotion {
    fn markers_at(&mut self, t: f64, out: &mut Vec<Marker>) {
        out.clear();
        if self.cursor >= self.frames.len() || self.frames[self.cursor].0 > t {
            self.cursor = 0; // time went back (or first call): search again
        }
        while self.cursor + 1 < self.frames.len() && self.frames[self.cursor + 1].0 <= t {
            self.cursor += 1;
        }
        if let Some((ft, ms)) = self.frames.get(self.cursor) {
            if *ft <= t {
                out.extend_from_slice(ms);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_hold_and_errors_name_the_line() {
        let mut m = CsvMotion::parse("t,id,x,y\n0,1,1.0,2.0\n0,2,3,4\n0.5,1,1.5,2\n", "a.csv").unwrap();
        assert_eq!(m.frame_count(), 2);
        let mut out = vec![];
        m.markers_at(0.25, &mut out);
        assert_eq!(out.len(), 2);
        m.markers_at(0.75, &mut out);
        assert_eq!(out.len(), 1);
        let e = CsvMotion::parse("t,id,x,y\n0,1,1,2\n0,1,zz,2\n", "b.csv").unwrap_err().to_string();
        assert!(e.contains("b.csv:3") && e.contains("zz"), "{e}");
    }

    #[test]
    fn time_going_back_is_refused_with_its_line() {
        let e = CsvMotion::parse("t,id,x,y\n0,1,1,2\n0.5,1,1,2\n0.25,1,1,2\n", "c.csv").unwrap_err().to_string();
        assert!(e.contains("c.csv:4") && e.contains("time goes back"), "{e}");
    }

    #[test]
    fn optional_columns_per_marker_parameters_and_empty_frames() {
        let text = "t,id,x,y,flattening,z,radius\n0,1,1,2,0.5,,3\n0,2,3,4,,1.5,\n1,,,,,,\n2,1,1,2,,,\n";
        let mut m = CsvMotion::parse(text, "d.csv").unwrap();
        assert_eq!(m.frame_count(), 3);
        let mut out = vec![];
        m.markers_at(0.0, &mut out);
        assert_eq!(out[0], Marker { flattening: Some(0.5), radius: Some(3.0), ..Marker::new_2d(1, 1.0, 2.0) });
        assert_eq!(out[1], Marker::new_3d(2, 3.0, 4.0, 1.5));
        m.markers_at(1.5, &mut out);
        assert!(out.is_empty(), "the empty row ends every marker");
        m.markers_at(2.0, &mut out);
        assert_eq!(out.len(), 1);
        for bad in ["t,id,x,y,mass\n", "t,id,x,y,z,z\n", "t,x,id,y\n"] {
            assert!(CsvMotion::parse(bad, "e.csv").unwrap_err().to_string().contains("header"), "{bad}");
        }
        let e = CsvMotion::parse("t,id,x,y,radius\n0,1,1,2,-1\n", "f.csv").unwrap_err().to_string();
        assert!(e.contains("f.csv:2") && e.contains("radius"), "{e}");
    }

    #[test]
    fn a_full_log_reads_back_what_was_written() {
        let ms = [
            Marker { stiffness: Some(250.0), ..Marker::new_3d(7, 0.5, -1.25, 0.125) },
            Marker { viscosity: Some(0.5), flattening: Some(0.25), ..Marker::new_2d(9, 2.0, 3.0) },
        ];
        let mut text = format!("{FULL_HEADER}\n");
        for m in &ms {
            text += &format!("{}\n", full_row(0.001, m));
        }
        text += &format!("{}\n", empty_row(0.002));
        let mut back = CsvMotion::parse(&text, "log.csv").unwrap();
        let mut out = vec![];
        back.markers_at(0.001, &mut out);
        assert_eq!(out, ms);
        back.markers_at(0.003, &mut out);
        assert!(out.is_empty());
    }
}
