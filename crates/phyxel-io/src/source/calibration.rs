//! Per-source calibration: where a sender's coordinates land on the grid.
//! Applied in this order: swap the axes, flip (negate) them, rotate about
//! the vertical axis, scale, offset;
//! 2D markers may be given a height; ids are remapped. Beside the mapping,
//! a source's markers may be given interaction parameters: per id, then for
//! every marker of the source ([`MarkerTable`]).

use std::collections::HashMap;

use phyxel::markers::MarkerParams;
use phyxel::Marker;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Mapping {
    /// Exchange x and y first.
    pub swap_xy: bool,
    pub flip_x: bool,
    pub flip_y: bool,
    /// Rotation about the vertical axis, in degrees anticlockwise (the
    /// sender's frame turned to meet the grid's).
    pub rotation: f32,
    /// Multipliers of x, y and z.
    pub scale: [f32; 3],
    /// Added after scaling (world units).
    pub offset: [f32; 3],
    /// World height given to 2D markers; unset, they take the model's
    /// `markers.height_offset` above the rest surface.
    pub height: Option<f32>,
    /// Added to every id not in `remap`.
    pub id_offset: u32,
    /// Explicit id pairs `[[from, to], ...]`.
    pub remap: Vec<[u32; 2]>,
}

impl Default for Mapping {
    fn default() -> Self {
        Mapping {
            swap_xy: false,
            flip_x: false,
            flip_y: false,
            rotation: 0.0,
            scale: [1.0; 3],
            offset: [0.0; 3],
            height: None,
            id_offset: 0,
            remap: Vec::new(),
        }
    }
}

impl Mapping {
    pub fn is_identity(&self) -> bool {
        *self == Mapping::default()
    }

    pub fn validate(&self) -> Result<(), String> {
        if !self.scale.iter().chain(&self.offset).all(|v| v.is_finite())
            || self.height.is_some_and(|h| !h.is_finite())
            || !self.rotation.is_finite()
        {
            return Err("mapping: scale, offset, rotation and height must be finite".into());
        }
        Ok(())
    }

    pub fn apply(&self, m: &Marker) -> Marker {
        let (mut x, mut y) = if self.swap_xy { (m.y, m.x) } else { (m.x, m.y) };
        if self.flip_x {
            x = -x;
        }
        if self.flip_y {
            y = -y;
        }
        if self.rotation != 0.0 {
            let (sn, cs) = self.rotation.to_radians().sin_cos();
            (x, y) = (cs * x - sn * y, sn * x + cs * y);
        }
        let z = match m.z {
            Some(z) => Some(z * self.scale[2] + self.offset[2]),
            None => self.height,
        };
        let id = self.remap.iter().find(|p| p[0] == m.id).map_or(m.id.wrapping_add(self.id_offset), |p| p[1]);
        Marker { id, x: x * self.scale[0] + self.offset[0], y: y * self.scale[1] + self.offset[1], z, ..*m }
    }
}

/// One id's parameters in a sources file (`[[source.marker]]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdParams {
    /// The id as the sender sends it (before `remap` and `id_offset`).
    pub id: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub viscosity: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flattening: Option<f32>,
}

impl IdParams {
    pub fn params(&self) -> MarkerParams {
        MarkerParams {
            radius: self.radius,
            stiffness: self.stiffness,
            viscosity: self.viscosity,
            flattening: self.flattening,
        }
    }
}

/// The parameters a source gives the markers that do not carry their own:
/// what a marker sends wins, then its id's entry, then the source's values
/// for every marker, then the model's marker section.
#[derive(Debug, Clone, Default)]
pub struct MarkerTable {
    every: MarkerParams,
    by_id: HashMap<u32, MarkerParams>,
}

impl MarkerTable {
    /// The table of a source's `markers` (every marker) and `marker` (per
    /// id) entries, checked: values in range, no id twice.
    pub fn new(every: &MarkerParams, by_id: &[IdParams]) -> Result<MarkerTable, String> {
        every.validate().map_err(|e| format!("markers: {e}"))?;
        let mut t = MarkerTable { every: *every, by_id: HashMap::new() };
        for e in by_id {
            let p = e.params();
            p.validate().map_err(|err| format!("marker id {}: {err}", e.id))?;
            if t.by_id.insert(e.id, p).is_some() {
                return Err(format!("marker id {} is given twice", e.id));
            }
        }
        Ok(t)
    }

    pub fn is_empty(&self) -> bool {
        self.every.is_empty() && self.by_id.is_empty()
    }

    pub fn apply(&self, m: &mut Marker) {
        if let Some(p) = self.by_id.get(&m.id) {
            p.fill(m);
        }
        self.every.fill(m);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_turns_anticlockwise_before_scale_and_offset() {
        let m = Mapping { rotation: 90.0, scale: [2.0, 2.0, 1.0], offset: [1.0, 0.0, 0.0], ..Mapping::default() };
        let a = m.apply(&Marker::new_2d(0, 1.0, 0.0));
        assert!((a.x - 1.0).abs() < 1e-6 && (a.y - 2.0).abs() < 1e-6, "{a:?}");
    }

    #[test]
    fn sent_parameters_win_over_the_id_table_over_the_source_values() {
        let every = MarkerParams { radius: Some(1.0), stiffness: Some(10.0), ..MarkerParams::default() };
        let ids = [IdParams { id: 3, radius: Some(2.0), stiffness: None, viscosity: Some(0.5), flattening: None }];
        let t = MarkerTable::new(&every, &ids).unwrap();
        let mut sent = Marker { flattening: Some(0.5), ..Marker::new_2d(3, 0.0, 0.0).with_radius(4.0) };
        t.apply(&mut sent);
        let p = sent.params();
        assert_eq!((p.radius, p.stiffness, p.viscosity, p.flattening), (Some(4.0), Some(10.0), Some(0.5), Some(0.5)));
        let mut other = Marker::new_2d(4, 0.0, 0.0);
        t.apply(&mut other);
        assert_eq!(other.params(), every);
        let bad = [IdParams { id: 1, radius: Some(-1.0), stiffness: None, viscosity: None, flattening: None }];
        assert!(MarkerTable::new(&MarkerParams::default(), &bad).unwrap_err().contains("marker id 1"));
        assert!(MarkerTable::new(&MarkerParams::default(), &[ids[0].clone(), ids[0].clone()])
            .unwrap_err()
            .contains("twice"));
    }

    #[test]
    fn order_is_swap_flip_scale_offset() {
        let m = Mapping {
            swap_xy: true,
            flip_y: true,
            scale: [2.0, 3.0, 1.0],
            offset: [10.0, 20.0, 0.0],
            height: Some(0.5),
            remap: vec![[7, 0]],
            id_offset: 100,
            ..Mapping::default()
        };
        let a = m.apply(&Marker::new_2d(7, 1.0, 2.0));
        assert_eq!((a.id, a.x, a.y, a.z), (0, 14.0, 17.0, Some(0.5)));
        assert_eq!(m.apply(&Marker::new_2d(1, 0.0, 0.0)).id, 101);
        assert!(Mapping::default().is_identity());
    }
}
