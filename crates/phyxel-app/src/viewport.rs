//! The 2D view's zoom and pan: which part of the grid the central panel
//! shows. By default the whole grid fits the panel, its aspect kept
//! (letterboxed); the wheel zooms about the pointer, a middle or right drag
//! pans, Home or F fits again. Kept apart from drawing, so that it is tested
//! as state.

use phyxel_gpu::render::{PictureMap, Window};

/// Zoom 1 is the fitted grid; the view goes from a quarter of it to 64×.
pub const ZOOM: std::ops::RangeInclusive<f32> = 0.25..=64.0;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Viewport {
    /// Magnification over the fitted grid.
    pub zoom: f32,
    /// The grid position (phyxels) at the panel's centre; `None`, the grid's centre.
    pub centre: Option<[f32; 2]>,
}

impl Default for Viewport {
    fn default() -> Self {
        Viewport { zoom: 1.0, centre: None }
    }
}

impl Viewport {
    /// Fit the whole grid again.
    pub fn fit(&mut self) {
        *self = Viewport::default();
    }

    pub fn is_fitted(&self) -> bool {
        *self == Viewport::default()
    }

    /// The mapping of a picture of `picture` pixels (or points) onto `grid`.
    pub fn map(&self, picture: [f32; 2], grid: [usize; 2]) -> PictureMap {
        let fit = (picture[0] / grid[0] as f32).min(picture[1] / grid[1] as f32);
        let middle = [0.5 * grid[0] as f32 - 0.5, 0.5 * grid[1] as f32 - 0.5];
        let window = Window { centre: self.centre.unwrap_or(middle), scale: fit * self.zoom };
        PictureMap::new(picture, grid).with_window(Some(window))
    }

    /// Zoom by `factor` keeping the grid position under `at` (a point of
    /// the picture) where it is.
    pub fn zoom_at(&mut self, factor: f32, at: [f32; 2], picture: [f32; 2], grid: [usize; 2]) {
        let map = self.map(picture, grid);
        let g = map.grid_at(at);
        let c = map.centre();
        let zoom = (self.zoom * factor).clamp(*ZOOM.start(), *ZOOM.end());
        let k = self.zoom / zoom;
        self.zoom = zoom;
        self.centre = Some([g[0] - (g[0] - c[0]) * k, g[1] - (g[1] - c[1]) * k]);
        self.keep_on_grid(grid);
    }

    /// Move the picture by `delta` (picture units, y down), as a drag does.
    pub fn pan(&mut self, delta: [f32; 2], picture: [f32; 2], grid: [usize; 2]) {
        let map = self.map(picture, grid);
        let (s, c) = (map.scale(), map.centre());
        self.centre = Some([c[0] - delta[0] / s, c[1] + delta[1] / s]);
        self.keep_on_grid(grid);
    }

    /// The panel's centre stays over the grid, so that the view cannot be lost.
    fn keep_on_grid(&mut self, grid: [usize; 2]) {
        if let Some(c) = &mut self.centre {
            c[0] = c[0].clamp(-0.5, grid[0] as f32 - 0.5);
            c[1] = c[1].clamp(-0.5, grid[1] as f32 - 0.5);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f32; 2], b: [f32; 2]) -> bool {
        (a[0] - b[0]).abs() < 1e-3 && (a[1] - b[1]).abs() < 1e-3
    }

    #[test]
    fn a_square_grid_fits_a_wide_panel_whole() {
        let v = Viewport::default();
        let m = v.map([1000.0, 500.0], [100, 100]);
        assert_eq!(m.scale(), 5.0, "the height fits: letterboxed left and right");
        // every corner phyxel is inside the picture
        for g in [[0.0, 0.0], [99.0, 0.0], [0.0, 99.0], [99.0, 99.0]] {
            let p = m.picture_at(g);
            assert!((0.0..=1000.0).contains(&p[0]) && (0.0..=500.0).contains(&p[1]), "{g:?} at {p:?}");
        }
        assert!(close(m.picture_at([-0.5, 99.5]), [250.0, 0.0]), "the grid's top-left corner");
    }

    #[test]
    fn zooming_keeps_the_point_under_the_pointer() {
        let (pic, grid) = ([800.0, 600.0], [200, 100]);
        let mut v = Viewport::default();
        let at = [610.0, 222.0];
        let before = v.map(pic, grid).grid_at(at);
        v.zoom_at(3.0, at, pic, grid);
        assert_eq!(v.zoom, 3.0);
        assert!(close(v.map(pic, grid).grid_at(at), before));
        v.zoom_at(1e6, at, pic, grid);
        assert_eq!(v.zoom, *ZOOM.end(), "clamped");
        v.fit();
        assert!(v.is_fitted());
    }

    #[test]
    fn a_drag_moves_the_grid_with_the_pointer_and_never_loses_it() {
        let (pic, grid) = ([400.0, 400.0], [100, 100]);
        let mut v = Viewport { zoom: 4.0, centre: None };
        let g = v.map(pic, grid).grid_at([100.0, 100.0]);
        v.pan([30.0, -20.0], pic, grid);
        assert!(close(v.map(pic, grid).grid_at([130.0, 80.0]), g), "the phyxel follows the pointer");
        v.pan([1e6, 1e6], pic, grid);
        let c = v.centre.unwrap();
        assert!(c[0] >= -0.5 && c[1] <= 99.5, "the centre stays on the grid: {c:?}");
    }
}
