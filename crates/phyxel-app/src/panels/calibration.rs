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
}

impl CalibrationPanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        ui.heading("Grid");
        ui.small("Drag the plane to move it, a corner to resize it; or type the values.");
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
                let result = match (&s.calibrator, &s.kind) {
                    (Some(c), Some(SourceKind::Network { spec })) => c.set(spec),
                    _ => Err("the source is not running".into()),
                };
                applied = Some((s.describe(), result));
            }
        }
        if let Some((name, result)) = applied {
            match result {
                Ok(()) => core.say(format!("{name}: calibration applied"), false),
                Err(e) => core.say(format!("{name}: {e}; the source keeps its calibration"), true),
            }
        }
    }

    /// The markers as spheres of radius R over the DPCM plane, in 3D (an
    /// orthographic orbit view), with the plane's handles.
    pub fn view(&mut self, ui: &mut egui::Ui, core: &mut Core) {
        let rect = ui.available_rect_before_wrap();
        let response = ui.allocate_rect(rect, Sense::click_and_drag());
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 0.0, Color32::from_rgb(28, 30, 36));
        let g = core.state.model.grid.clone();
        let e = g.extent();
        let markers = core.frame.as_ref().map(|f| f.markers.clone()).unwrap_or_default();
        // the view is fixed on the markers (their centre), so that dragging
        // the plane moves the plane; without markers, on the grid
        let gc = [g.origin[0] + 0.5 * e[0], g.origin[1] + 0.5 * e[1]];
        let c = if markers.is_empty() {
            [gc[0], gc[1], g.plane]
        } else {
            let n = markers.len() as f32;
            [markers.iter().map(|m| m.x).sum::<f32>() / n, markers.iter().map(|m| m.y).sum::<f32>() / n, g.plane]
        };
        let mut reach = (gc[0] - c[0]).hypot(gc[1] - c[1]) + 0.5 * e[0].hypot(e[1]);
        for m in &markers {
            reach = reach.max((m.x - c[0]).abs()).max((m.y - c[1]).abs());
        }
        let scale = 0.42 * rect.width().min(rect.height()) / reach.max(1e-6);
        let (yaw, elev) = (self.camera[0].to_radians(), self.camera[1].to_radians());
        let project = |x: f32, y: f32, z: f32| -> Pos2 {
            let (dx, dy, dz) = (x - c[0], y - c[1], z - c[2]);
            let x1 = yaw.cos() * dx - yaw.sin() * dy;
            let y1 = yaw.sin() * dx + yaw.cos() * dy;
            rect.center() + Vec2::new(x1 * scale, -(y1 * elev.sin() + dz * elev.cos()) * scale)
        };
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
                let depth = yaw.sin() * (m.x - c[0]) + yaw.cos() * (m.y - c[1]);
                (depth, project(m.x, m.y, z), r * scale)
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
        // handles: drag the plane's centre to move it, a corner to resize it
        let centre = project(gc[0], gc[1], g.plane);
        painter.circle_filled(centre, 6.0, Color32::WHITE);
        for p in &corners {
            painter.rect_filled(Rect::from_center_size(*p, Vec2::splat(9.0)), 1.0, Color32::WHITE);
        }
        painter.text(
            rect.left_bottom() + Vec2::new(10.0, -10.0),
            egui::Align2::LEFT_BOTTOM,
            format!(
                "{} markers · grid {:.3} × {:.3} at ({:.3}, {:.3}), plane {:.3} · x red, y green",
                markers.len(),
                e[0],
                e[1],
                g.origin[0],
                g.origin[1],
                g.plane
            ),
            egui::FontId::proportional(13.0),
            Color32::from_gray(220),
        );
        if response.drag_started() {
            let at = response.interact_pointer_pos().unwrap_or_default();
            let grab = if corners.iter().any(|p| p.distance(at) < 12.0) { 2 } else { 1 };
            ui.memory_mut(|m| m.data.insert_temp(egui::Id::unique("calib-grab"), grab));
        }
        if response.dragged() {
            let grab: u8 = ui.memory(|m| m.data.get_temp(egui::Id::unique("calib-grab")).unwrap_or(1));
            let d = response.drag_delta();
            if grab == 2 {
                // a corner: scale about the centre by how far the pointer moved from it
                if let Some(at) = response.interact_pointer_pos() {
                    let before = (at - d).distance(centre).max(1.0);
                    let k = at.distance(centre) / before;
                    let e = core.state.resize_grid(k);
                    core.apply(e);
                }
            } else {
                // screen → world on the plane (the inverse of the projection's ground part)
                let (sx, sy) = (d.x / scale, -d.y / (scale * elev.sin().max(0.2)));
                let (wx, wy) = (yaw.cos() * sx + yaw.sin() * sy, -yaw.sin() * sx + yaw.cos() * sy);
                let e = core.state.move_grid(wx, wy);
                core.apply(e);
            }
        }
    }
}
