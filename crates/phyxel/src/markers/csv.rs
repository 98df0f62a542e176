//! CSV motion files: a header line, then `t,id,x,y[,z]` rows (t in seconds).
//! Rows with the same `t` form one frame; a marker absent from a frame has
//! vanished. Playback holds the newest frame at or before the time asked.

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
        let three_d = match cols.iter().map(String::as_str).collect::<Vec<_>>().as_slice() {
            ["t", "id", "x", "y"] => false,
            ["t", "id", "x", "y", "z"] => true,
            _ => {
                return Err(err(
                    hl + 1,
                    format!("expected the header `t,id,x,y` or `t,id,x,y,z`, got `{}`", header.trim()),
                ))
            }
        };
        let mut rows: Vec<(f64, Marker)> = Vec::new();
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
            let t = num(0)?;
            let id: u32 =
                f[1].parse().map_err(|_| err(ln + 1, format!("id `{}` is not a non-negative integer", f[1])))?;
            let (x, y) = (num(2)? as f32, num(3)? as f32);
            let m = if three_d { Marker::new_3d(id, x, y, num(4)? as f32) } else { Marker::new_2d(id, x, y) };
            rows.push((t, m));
        }
        // stable sort keeps file order within a frame
        rows.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut frames: Vec<(f64, Vec<Marker>)> = Vec::new();
        for (t, m) in rows {
            match frames.last_mut() {
                Some((ft, ms)) if *ft == t => ms.push(m),
                _ => frames.push((t, vec![m])),
            }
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
}
