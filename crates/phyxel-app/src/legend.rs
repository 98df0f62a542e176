//! What the view's picture means: the colour bar of the colour-map mode,
//! with its range in world units, and the readout of the phyxel under the
//! pointer (its height z and rest length L).

use egui::{Color32, Pos2, Rect, Stroke, StrokeKind, Vec2};
use phyxel_gpu::render::{Look, RenderMode};

use crate::engine::Probe;

/// A length in the unit that reads best (m, mm or µm).
pub fn length(v: f32) -> String {
    let a = v.abs();
    if a >= 0.1 {
        format!("{v:.3} m")
    } else if a >= 1e-4 || a == 0.0 {
        format!("{:.2} mm", v * 1e3)
    } else {
        format!("{:.1} µm", v * 1e6)
    }
}

/// The colour bar at the right of the view: u from −range (bottom) to
/// +range (top), through the look's palette; `look.range` is the one drawn.
/// With the automatic range (`automatic`) a click on it finds the range
/// again: true then.
pub fn colour_bar(ui: &egui::Ui, rect: Rect, look: &Look, automatic: bool) -> bool {
    if look.mode != RenderMode::Colormap || look.range <= 0.0 || rect.height() < 200.0 {
        return false;
    }
    let painter = ui.painter_at(rect);
    let title = painter.layout_no_wrap(
        "deformation u = z − L0".into(),
        egui::FontId::proportional(11.0),
        Color32::from_gray(200),
    );
    let h = (0.4 * rect.height()).clamp(120.0, 260.0);
    let bar = Rect::from_min_size(rect.right_bottom() + Vec2::new(-26.0, -h - 70.0), Vec2::new(14.0, h));
    // wide enough for the labels and the title, which sits inside it above the bar
    let width = (title.size().x + 12.0).max(98.0);
    let back = Rect::from_min_max(Pos2::new(bar.max.x + 6.0 - width, bar.min.y - 22.0), bar.max + Vec2::new(6.0, 18.0));
    let response = ui.interact(back, ui.scope_id().with("colour bar"), egui::Sense::click());
    let lit = automatic && response.hovered();
    painter.rect_filled(back, 4.0, Color32::from_black_alpha(if lit { 190 } else { 150 }));
    let n = 64;
    for k in 0..n {
        let x = (k as f32 + 0.5) / n as f32;
        let [r, g, b] = look.palette.rgb(x);
        let y0 = bar.bottom() - bar.height() * k as f32 / n as f32;
        let cell =
            Rect::from_min_max(Pos2::new(bar.left(), y0 - bar.height() / n as f32 - 0.5), Pos2::new(bar.right(), y0));
        painter.rect_filled(cell, 0.0, Color32::from_rgb(r, g, b));
    }
    painter.rect_stroke(bar, 0.0, Stroke::new(1.0, Color32::from_gray(160)), StrokeKind::Outside);
    let label = |y: f32, text: String| {
        painter.text(
            Pos2::new(bar.left() - 6.0, y),
            egui::Align2::RIGHT_CENTER,
            text,
            egui::FontId::proportional(12.0),
            Color32::from_gray(230),
        );
    };
    label(bar.top(), format!("+{}", length(look.range)));
    label(bar.center().y, "u = 0".into());
    label(bar.bottom(), format!("−{}", length(look.range)));
    painter.galley(Pos2::new(back.center().x - 0.5 * title.size().x, back.top() + 3.0), title, Color32::WHITE);
    if !automatic {
        return false;
    }
    response
        .on_hover_text(
            "The automatic range follows the field: it grows when the field outgrows it by a quarter, \
             and never shrinks by itself, so what you see stays comparable. Click to find it again \
             from the field as it is now; a new preset or scene, and a reset, find it again too.",
        )
        .clicked()
}

/// The readout under the pointer, at the view's bottom left, `up` points
/// above its edge (over the hints).
pub fn readout(ui: &egui::Ui, rect: Rect, up: f32, probe: &Probe, world: [f32; 2], l0: f32) {
    let text = format!(
        "phyxel ({}, {}) at ({:.4}, {:.4}) · z = {} · L = {} · u = z − L0 = {}",
        probe.at[0],
        probe.at[1],
        world[0],
        world[1],
        length(probe.height),
        length(probe.rest_length),
        length(probe.height - l0),
    );
    let painter = ui.painter_at(rect);
    // wrapped to the view, short of the colour bar
    let galley =
        painter.layout(text, egui::FontId::monospace(11.0), Color32::from_gray(235), (rect.width() - 130.0).max(120.0));
    let at = rect.left_bottom() + Vec2::new(8.0, -up - galley.size().y - 14.0);
    painter.rect_filled(
        Rect::from_min_size(at, galley.size() + Vec2::new(10.0, 6.0)),
        3.0,
        Color32::from_black_alpha(160),
    );
    painter.galley(at + Vec2::new(5.0, 3.0), galley, Color32::from_gray(235));
}

#[cfg(test)]
mod tests {
    #[test]
    fn lengths_read_in_their_unit() {
        assert_eq!(super::length(0.25), "0.250 m");
        assert_eq!(super::length(-0.0042), "-4.20 mm");
        assert_eq!(super::length(3e-6), "3.0 µm");
    }
}
