//! The calibration mode (paper §7.1): the grid placed against the markers,
//! by typed values, its handles in a 3D view, or a fit; each network
//! source's mapping.

use egui::{Color32, Pos2, Rect, Sense, Stroke, Vec2};
use phyxel::Marker;
use phyxel_session::SourceKind;

use crate::core::Core;

pub struct CalibrationPanel {
    /// The view's camera: yaw and elevation, degrees.
    pub camera: [f32; 2],
    /// Zoom over the framing, and the pan (points).
    pub zoom: f32,
    pub pan: Vec2,
    /// Where the view looks, found once (F finds it again).
    pub framing: Option<Framing>,
    /// The preset it was found for (another one is framed afresh).
    pub framed_for: String,
}

impl Default for CalibrationPanel {
    fn default() -> Self {
        CalibrationPanel { camera: [-30.0, 35.0], zoom: 1.0, pan: Vec2::ZERO, framing: None, framed_for: String::new() }
    }
}

impl CalibrationPanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        ui.heading("Grid");
        ui.small("In the view: drag a corner to resize the grid, the plane to move it, the background to turn the view; or type the values.");
        let g = core.state.model.grid.clone();
        let mut origin = g.origin;
        let mut extent = g.extent();
        let mut plane = g.plane;
        let mut changed = false;
        ui.horizontal(|ui| {
            ui.label("origin");
            changed |= crate::widgets::number(ui, &mut origin[0], |d| d.speed(0.01)).changed();
            changed |= crate::widgets::number(ui, &mut origin[1], |d| d.speed(0.01)).changed();
        });
        ui.horizontal(|ui| {
            ui.label("extent");
            changed |= crate::widgets::number(ui, &mut extent[0], |d| d.speed(0.01).range(1e-3..=1e6)).changed();
            changed |= crate::widgets::number(ui, &mut extent[1], |d| d.speed(0.01).range(1e-3..=1e6)).changed();
        });
        ui.horizontal(|ui| {
            ui.label("plane height");
            changed |= crate::widgets::number(ui, &mut plane, |d| d.speed(0.01)).changed();
        });
        if changed {
            let e = core.state.edit_model("grid", |m| {
                m.grid.origin = origin;
                m.grid.extent = Some(extent);
                m.grid.plane = plane;
            });
            core.apply(e);
        }
        if ui.button("Fit to markers").clicked() {
            let markers = core.frame.as_ref().map(|f| f.markers.clone()).unwrap_or_default();
            let e = core.state.fit_to_markers(&markers);
            core.apply(e);
            self.framing = None; // and the view frames the new grid
        }
        ui.horizontal(|ui| {
            ui.label("view");
            ui.add(egui::Slider::new(&mut self.camera[0], -180.0..=180.0).text("yaw °"));
        });
        ui.add(egui::Slider::new(&mut self.camera[1], 5.0..=90.0).text("elevation °"));
        ui.separator();
        ui.heading("Source mappings");
        ui.small(
            "Each network source's axes, rotation, scale, offset, 2D height and marker parameters \
             (what a marker sends wins, then its id's entry, then the source's); Apply changes it as it runs.",
        );
        let mut applied = None;
        let model_markers = core.state.model.markers.clone();
        for s in &mut core.sources {
            let key = s.key;
            let Some(SourceKind::Network { spec }) = &mut s.kind else { continue };
            let mut apply = false;
            egui::CollapsingHeader::new(spec.display_name()).id_salt(key).show(ui, |ui| {
                let m = &mut spec.mapping;
                ui.horizontal(|ui| {
                    ui.checkbox(&mut m.swap_xy, "swap x, y");
                    ui.checkbox(&mut m.flip_x, "flip x");
                    ui.checkbox(&mut m.flip_y, "flip y");
                });
                ui.add(egui::Slider::new(&mut m.rotation, -180.0..=180.0).text("rotation °"));
                for (k, a) in ["x", "y", "z"].iter().enumerate() {
                    ui.horizontal(|ui| {
                        ui.label(format!("{a}: scale"));
                        crate::widgets::number(ui, &mut m.scale[k], |d| d.speed(0.01));
                        ui.label("offset");
                        crate::widgets::number(ui, &mut m.offset[k], |d| d.speed(0.01));
                    });
                }
                let mut h = m.height.is_some();
                ui.horizontal(|ui| {
                    ui.checkbox(&mut h, "2D height");
                    let mut v = m.height.unwrap_or(0.0);
                    if h {
                        crate::widgets::number(ui, &mut v, |d| d.speed(0.005));
                    }
                    m.height = h.then_some(v);
                });
                ui.separator();
                ui.label("Every marker of this source that sends no parameters of its own:");
                crate::widgets::marker_params(ui, &mut spec.markers, &model_markers);
                let mut remove = None;
                for (k, e) in spec.marker.iter_mut().enumerate() {
                    ui.horizontal(|ui| {
                        ui.label("id");
                        crate::widgets::number(ui, &mut e.id, |d| d);
                        if ui.small_button("remove").clicked() {
                            remove = Some(k);
                        }
                    });
                    let mut p = e.params();
                    crate::widgets::marker_params(ui, &mut p, &model_markers);
                    (e.radius, e.stiffness, e.viscosity, e.flattening) =
                        (p.radius, p.stiffness, p.viscosity, p.flattening);
                }
                if let Some(k) = remove {
                    spec.marker.remove(k);
                }
                if ui.button("Add an id's parameters").clicked() {
                    let id = spec.marker.iter().map(|e| e.id + 1).max().unwrap_or(0);
                    spec.marker.push(phyxel_io::source::IdParams {
                        id,
                        radius: None,
                        stiffness: None,
                        viscosity: None,
                        flattening: None,
                    });
                }
                apply = ui.button("Apply").clicked();
            });
            if apply {
                // in place: the port, its counters and its frame numbering stay
                if let Some(SourceKind::Network { spec }) = &s.kind {
                    applied = Some((s.describe(), key, spec.clone()));
                }
            }
        }
        let applied = applied.map(|(name, key, spec)| (name, core.apply_mapping(key, spec)));
        if let Some((name, result)) = applied {
            match result {
                Ok(()) => core.say(format!("{name}: calibration applied"), false),
                Err(e) => core.say(format!("{name}: {e}; the source keeps its calibration"), true),
            }
        }
    }

    /// The markers as spheres of radius R over the DPCM plane, in 3D (an
    /// orthographic orbit view), with the plane's handles: a corner resizes
    /// the grid (the opposite corner fixed), the plane or its centre moves
    /// it, the background orbits the view; a middle or right drag pans, the
    /// wheel zooms, Home or F frames it all again. The view is framed once
    /// and holds still, so a handle stays under the pointer.
    pub fn view(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        let rect = ui.available_rect_before_wrap();
        let response = ui.allocate_rect(rect, Sense::click_and_drag());
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 0.0, Color32::from_rgb(28, 30, 36));
        let g = core.state.model.grid.clone();
        let e = g.extent();
        let markers = core.frame.as_ref().map(|f| f.markers.clone()).unwrap_or_default();
        if ui.input(|i| i.key_pressed(egui::Key::Home) || i.key_pressed(egui::Key::F))
            && !ui.ctx().egui_wants_keyboard_input()
        {
            (self.zoom, self.pan, self.framing) = (1.0, Vec2::ZERO, None);
        }
        // framed once (and again on F): the view never follows the markers or
        // the plane by itself, so what is dragged moves and stays under the pointer
        if self.framed_for != core.state.preset {
            (self.framing, self.framed_for) = (None, core.state.preset.clone());
        }
        let framing = *self.framing.get_or_insert_with(|| Framing::of(&g, &markers, rect.size()));
        if response.hovered() {
            let (scroll, pinch) = ui.input(|i| (i.smooth_scroll_delta.y, i.zoom_delta()));
            self.zoom = (self.zoom * (scroll / 300.0).exp() * pinch).clamp(0.1, 50.0);
        }
        let cam = Camera {
            centre: framing.centre,
            scale: framing.scale * self.zoom,
            yaw: self.camera[0].to_radians(),
            elev: self.camera[1].to_radians(),
            origin: rect.center() + self.pan,
        };
        let project = |x: f32, y: f32, z: f32| cam.project([x, y, z]);
        // the plane: its outline, a few phyxel rows, its axes
        let corners = [
            project(g.origin[0], g.origin[1], g.plane),
            project(g.origin[0] + e[0], g.origin[1], g.plane),
            project(g.origin[0] + e[0], g.origin[1] + e[1], g.plane),
            project(g.origin[0], g.origin[1] + e[1], g.plane),
        ];
        painter.add(egui::Shape::convex_polygon(
            corners.to_vec(),
            Color32::from_rgba_unmultiplied(90, 120, 160, 60),
            Stroke::new(1.5, Color32::from_rgb(140, 170, 220)),
        ));
        for k in 1..8 {
            let t = k as f32 / 8.0;
            let grid_line = Stroke::new(0.5, Color32::from_rgba_unmultiplied(140, 170, 220, 90));
            painter.line_segment(
                [
                    project(g.origin[0] + t * e[0], g.origin[1], g.plane),
                    project(g.origin[0] + t * e[0], g.origin[1] + e[1], g.plane),
                ],
                grid_line,
            );
            painter.line_segment(
                [
                    project(g.origin[0], g.origin[1] + t * e[1], g.plane),
                    project(g.origin[0] + e[0], g.origin[1] + t * e[1], g.plane),
                ],
                grid_line,
            );
        }
        painter.line_segment([corners[0], corners[1]], Stroke::new(2.5, Color32::from_rgb(230, 80, 70)));
        painter.line_segment([corners[0], corners[3]], Stroke::new(2.5, Color32::from_rgb(90, 200, 90)));
        // the markers, far ones first
        let z2d = g.plane + core.state.model.ground.rest_length + core.state.model.markers.height_offset;
        let mut ms: Vec<(f32, Pos2, f32)> = markers
            .iter()
            .map(|m: &Marker| {
                let z = m.z.unwrap_or(z2d);
                let r = m.radius.unwrap_or(core.state.model.markers.radius);
                (cam.depth([m.x, m.y]), project(m.x, m.y, z), r * cam.scale)
            })
            .collect();
        ms.sort_by(|a, b| b.0.total_cmp(&a.0));
        for (_, p, r) in ms {
            painter.circle(
                p,
                r.max(1.5),
                Color32::from_rgba_unmultiplied(240, 190, 90, 110),
                Stroke::new(1.0, Color32::from_rgb(250, 210, 120)),
            );
        }
        // what a drag starting here would do, and the handles, lit under the pointer
        let hover = response.hover_pos().map(|p| Grab::at(p, &corners));
        let grabbed = grab_of(ui, &response, &corners);
        let grab = grabbed.map(|(g, _)| g);
        let lit = grab.or(hover);
        let centre = project(g.origin[0] + 0.5 * e[0], g.origin[1] + 0.5 * e[1], g.plane);
        let lit_colour = Color32::from_rgb(255, 210, 90);
        painter.circle_filled(centre, 6.0, if lit == Some(Grab::Move) { lit_colour } else { Color32::WHITE });
        for (k, p) in corners.iter().enumerate() {
            let c = if lit == Some(Grab::Corner(k)) { lit_colour } else { Color32::WHITE };
            painter.rect_filled(Rect::from_center_size(*p, Vec2::splat(10.0)), 1.0, c);
        }
        let hint = match lit {
            Some(Grab::Corner(_)) => "drag: resize the grid, the opposite corner fixed",
            Some(Grab::Move) => "drag: move the grid",
            _ => "drag: orbit · middle or right drag: pan · wheel: zoom · F: frame",
        };
        painter.text(
            rect.left_bottom() + Vec2::new(10.0, -10.0),
            egui::Align2::LEFT_BOTTOM,
            format!(
                "{} · grid {:.3} × {:.3} at ({:.3}, {:.3}), plane {:.3} · x red, y green\n{hint}",
                crate::widgets::count(markers.len() as u64, "marker", "markers"),
                e[0],
                e[1],
                g.origin[0],
                g.origin[1],
                g.plane
            ),
            egui::FontId::proportional(13.0),
            Color32::from_gray(220),
        );
        if let (Some((grab, d)), Some(at)) = (grabbed, response.interact_pointer_pos()) {
            match grab {
                Grab::Corner(k) => {
                    let e = core.state.resize_grid_from(k, cam.on_plane(at));
                    core.apply(e);
                }
                Grab::Move => {
                    let (a, b) = (cam.on_plane(at - d), cam.on_plane(at));
                    let e = core.state.move_grid(b[0] - a[0], b[1] - a[1]);
                    core.apply(e);
                }
                Grab::Orbit => {
                    self.camera[0] = (self.camera[0] - 0.4 * d.x + 180.0).rem_euclid(360.0) - 180.0;
                    self.camera[1] = (self.camera[1] + 0.4 * d.y).clamp(5.0, 90.0);
                }
                Grab::Pan => self.pan += d,
            }
        }
    }
}

/// What the drag under way holds, and how far the pointer went this frame.
/// The handle is picked where the button went down, not where the pointer
/// is when egui recognises the drag (a brisk drag is a dozen pixels on by
/// then, off a corner); the first frame's motion is counted from the press.
fn grab_of(ui: &egui::Ui, response: &egui::Response, corners: &[Pos2; 4]) -> Option<(Grab, Vec2)> {
    let id = response.id.with("grab");
    let pressed_at = ui.input(|i| i.pointer.press_origin());
    if response.drag_started() {
        let at = pressed_at.or(response.interact_pointer_pos()).unwrap_or_default();
        let grab = if response.dragged_by(egui::PointerButton::Primary) { Grab::at(at, corners) } else { Grab::Pan };
        ui.data_mut(|d| d.insert_temp(id, grab));
        let now = response.interact_pointer_pos().unwrap_or(at);
        return Some((grab, now - at));
    }
    let grab: Grab = response.dragged().then(|| ui.data(|d| d.get_temp(id))).flatten()?;
    Some((grab, response.drag_delta()))
}

/// What a drag in the calibration view takes hold of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Grab {
    /// Corner k of the plane (0: the origin's, counter-clockwise).
    Corner(usize),
    /// The plane itself, or its centre.
    Move,
    /// The background: the camera turns.
    Orbit,
    Pan,
}

impl Grab {
    /// What a primary drag from `at` takes, given the plane's corners on screen.
    pub fn at(at: Pos2, corners: &[Pos2; 4]) -> Grab {
        if let Some(k) = (0..4).find(|&k| corners[k].distance(at) < 12.0) {
            return Grab::Corner(k);
        }
        // inside the convex quad: the same side of each edge
        let side = |a: Pos2, b: Pos2| (b - a).x * (at - a).y - (b - a).y * (at - a).x;
        let s: Vec<f32> = (0..4).map(|k| side(corners[k], corners[(k + 1) % 4])).collect();
        if s.iter().all(|v| *v >= 0.0) || s.iter().all(|v| *v <= 0.0) {
            Grab::Move
        } else {
            Grab::Orbit
        }
    }
}

/// Where the calibration view looks and how far it sees: on the markers'
/// centre, else the grid's, far enough for both; found once, then held.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Framing {
    pub centre: [f32; 3],
    /// Points per world unit at zoom 1.
    pub scale: f32,
}

impl Framing {
    pub fn of(g: &phyxel::model::Grid, markers: &[Marker], size: Vec2) -> Framing {
        let e = g.extent();
        let gc = [g.origin[0] + 0.5 * e[0], g.origin[1] + 0.5 * e[1]];
        let c = if markers.is_empty() {
            [gc[0], gc[1], g.plane]
        } else {
            let n = markers.len() as f32;
            [markers.iter().map(|m| m.x).sum::<f32>() / n, markers.iter().map(|m| m.y).sum::<f32>() / n, g.plane]
        };
        let mut reach = (gc[0] - c[0]).hypot(gc[1] - c[1]) + 0.5 * e[0].hypot(e[1]);
        for m in markers {
            reach = reach.max((m.x - c[0]).abs()).max((m.y - c[1]).abs());
        }
        Framing { centre: c, scale: 0.42 * size.x.min(size.y) / reach.max(1e-6) }
    }
}

/// The orthographic orbit camera: world → screen, and screen → the plane.
#[derive(Debug, Clone, Copy)]
pub struct Camera {
    pub centre: [f32; 3],
    pub scale: f32,
    pub yaw: f32,
    pub elev: f32,
    /// Where the centre lands on screen.
    pub origin: Pos2,
}

impl Camera {
    pub fn project(&self, p: [f32; 3]) -> Pos2 {
        let (dx, dy, dz) = (p[0] - self.centre[0], p[1] - self.centre[1], p[2] - self.centre[2]);
        let x1 = self.yaw.cos() * dx - self.yaw.sin() * dy;
        let y1 = self.yaw.sin() * dx + self.yaw.cos() * dy;
        self.origin + Vec2::new(x1 * self.scale, -(y1 * self.elev.sin() + dz * self.elev.cos()) * self.scale)
    }

    /// How far a point of the plane is from the viewer (larger: farther).
    pub fn depth(&self, p: [f32; 2]) -> f32 {
        self.yaw.sin() * (p[0] - self.centre[0]) + self.yaw.cos() * (p[1] - self.centre[1])
    }

    /// The point of the plane (at the centre's height) under a screen point:
    /// the projection's inverse there.
    pub fn on_plane(&self, s: Pos2) -> [f32; 2] {
        let x1 = (s.x - self.origin.x) / self.scale;
        let y1 = -(s.y - self.origin.y) / (self.scale * self.elev.sin().max(0.05));
        let (dx, dy) = (self.yaw.cos() * x1 + self.yaw.sin() * y1, -self.yaw.sin() * x1 + self.yaw.cos() * y1);
        [self.centre[0] + dx, self.centre[1] + dy]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plane_under_the_pointer_is_the_projections_inverse() {
        let cam = Camera { centre: [1.0, 2.0, 0.5], scale: 80.0, yaw: 0.6, elev: 0.7, origin: Pos2::new(400.0, 300.0) };
        for p in [[1.0, 2.0], [3.5, -1.0], [-2.0, 0.25]] {
            let back = cam.on_plane(cam.project([p[0], p[1], 0.5]));
            assert!((back[0] - p[0]).abs() < 1e-4 && (back[1] - p[1]).abs() < 1e-4, "{p:?} -> {back:?}");
        }
    }

    /// A brisk drag — 14 px between the press and the next frame — takes
    /// the corner the button went down on, and moves the whole way.
    #[test]
    fn a_brisk_drag_takes_the_handle_under_the_press() {
        let ctx = egui::Context::default();
        let corners =
            [Pos2::new(100.0, 300.0), Pos2::new(300.0, 300.0), Pos2::new(320.0, 150.0), Pos2::new(80.0, 150.0)];
        let press = corners[1];
        let button = |pos, pressed| egui::Event::PointerButton {
            pos,
            button: egui::PointerButton::Primary,
            pressed,
            modifiers: Default::default(),
        };
        let frames = [
            vec![egui::Event::PointerMoved(press)],
            vec![button(press, true)],
            vec![egui::Event::PointerMoved(press + Vec2::new(14.0, -2.0))],
            vec![egui::Event::PointerMoved(press + Vec2::new(20.0, -4.0))],
            vec![button(press + Vec2::new(20.0, -4.0), false)],
        ];
        let mut seen = Vec::new();
        for (k, events) in frames.into_iter().enumerate() {
            let input = egui::RawInput {
                screen_rect: Some(Rect::from_min_size(Pos2::ZERO, Vec2::new(640.0, 480.0))),
                time: Some(k as f64 * 0.5),
                events,
                ..Default::default()
            };
            let mut out = ctx.run_ui(input, |ui| {
                let rect = ui.max_rect();
                let response = ui.allocate_rect(rect, egui::Sense::click_and_drag());
                if let Some(g) = grab_of(ui, &response, &corners) {
                    seen.push(g);
                }
            });
            out.textures_delta.clear(); // no painter here
        }
        assert!(!seen.is_empty(), "the drag was never seen");
        assert!(seen.iter().all(|(g, _)| *g == Grab::Corner(1)), "{seen:?}");
        let moved = seen.iter().fold(Vec2::ZERO, |a, (_, d)| a + *d);
        assert!((moved - Vec2::new(20.0, -4.0)).length() < 0.5, "moved {moved:?} of (20, -4)");
    }

    #[test]
    fn a_drag_takes_a_corner_the_plane_or_the_background() {
        let c = [Pos2::new(100.0, 300.0), Pos2::new(300.0, 300.0), Pos2::new(320.0, 150.0), Pos2::new(80.0, 150.0)];
        assert_eq!(Grab::at(Pos2::new(305.0, 295.0), &c), Grab::Corner(1));
        assert_eq!(Grab::at(Pos2::new(200.0, 220.0), &c), Grab::Move);
        assert_eq!(Grab::at(Pos2::new(500.0, 50.0), &c), Grab::Orbit, "the empty background does not move the grid");
    }
}
