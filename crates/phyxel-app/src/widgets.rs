//! Small editors the panels share.

/// A number field that takes a typed value when the user commits it —
/// Enter or leaving the field; Esc puts the old value back — not at every
/// keystroke: typing `0.25` must not apply `0` (refused, and the field
/// rewritten under the cursor) on the way. Dragging changes it live.
/// `build` sets the field's speed, range, prefix…
pub fn number<N: egui::emath::Numeric>(
    ui: &mut egui::Ui,
    value: &mut N,
    build: impl FnOnce(egui::DragValue<'_>) -> egui::DragValue<'_>,
) -> egui::Response {
    let before = *value;
    let r = ui.add(build(egui::DragValue::new(value).update_while_editing(false)));
    // egui commits a typed value when the field loses focus, and Esc makes it
    // lose focus a frame before it looks for Esc: remember the Esc, undo the commit
    let esc = ui.input(|i| i.key_pressed(egui::Key::Escape));
    let flag = r.id.with("escaped");
    if esc && (r.has_focus() || r.lost_focus()) {
        ui.data_mut(|d| d.insert_temp(flag, true));
    }
    let escaped = ui.data(|d| d.get_temp::<bool>(flag).unwrap_or(false));
    if escaped && r.changed() {
        *value = before;
    }
    if escaped && !r.has_focus() && !esc {
        ui.data_mut(|d| d.remove::<bool>(flag));
    }
    r
}

/// A value in a few significant digits, as a label shows it.
pub fn short(v: f64) -> String {
    if v == 0.0 || (1e-3..1e5).contains(&v.abs()) {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        format!("{v:.3e}")
    }
}

use phyxel::markers::MarkerParams;
use phyxel::model::MarkerDefaults;

/// A marker's own parameters, each either the model's (unticked, shown
/// greyed with the model's value) or a value of its own. The drag values
/// cannot leave the valid range (R, f > 0; Km, Zm ≥ 0).
pub fn marker_params(ui: &mut egui::Ui, p: &mut MarkerParams, model: &MarkerDefaults) {
    let rows: [(&str, f64, f64, f64); 4] = [
        ("radius", model.radius as f64, 1e-6, 0.001),
        ("stiffness", model.stiffness, 0.0, 1.0),
        ("viscosity", model.viscosity, 0.0, 0.01),
        ("flattening", model.flattening as f64, 1e-3, 0.01),
    ];
    for (name, default, min, speed) in rows {
        ui.horizontal(|ui| {
            let mut own = p.get(name).is_some();
            ui.checkbox(&mut own, name);
            let mut v = p.get(name).unwrap_or(default);
            ui.add_enabled_ui(own, |ui| number(ui, &mut v, |d| d.speed(speed).range(min..=f64::MAX)));
            if !own {
                ui.weak("(the model's)");
            }
            p.set(name, own.then_some(v));
        });
    }
}

/// `n` things in words, the plural when it is one: "1 source", "3 sources", "no source".
pub fn count(n: impl Into<u64>, one: &str, many: &str) -> String {
    match n.into() {
        0 => format!("no {one}"),
        1 => format!("1 {one}"),
        n => format!("{n} {many}"),
    }
}

#[cfg(test)]
mod count_tests {
    #[test]
    fn one_is_singular() {
        assert_eq!(super::count(1u32, "source", "sources"), "1 source");
        assert_eq!(super::count(3u64, "source", "sources"), "3 sources");
        assert_eq!(super::count(0u32, "frame", "frames"), "no frame");
    }
}

/// On a software renderer the app draws 1 to 5 frames a second; a pointer
/// that reaches a control and clicks it between two frames (one frame's
/// input holds the move, the press and the release) must still click it,
/// with no frame for the pointer to rest on it first.
#[cfg(test)]
mod slow_frames {
    #[test]
    fn a_click_that_arrives_with_its_move_in_one_frame_is_taken() {
        let ctx = egui::Context::default();
        let button = |pos, pressed| egui::Event::PointerButton {
            pos,
            button: egui::PointerButton::Primary,
            pressed,
            modifiers: Default::default(),
        };
        let mut clicks = 0;
        let mut at = egui::Pos2::ZERO;
        for k in 0..3 {
            // the first frame places the button; the second brings the
            // pointer to it, presses and releases, all in one frame's input
            let events = match k {
                0 => vec![egui::Event::PointerMoved(egui::Pos2::new(400.0, 300.0))],
                1 => vec![egui::Event::PointerMoved(at), button(at, true), button(at, false)],
                _ => vec![],
            };
            let input = egui::RawInput {
                screen_rect: Some(egui::Rect::from_min_size(egui::Pos2::ZERO, egui::Vec2::new(640.0, 480.0))),
                time: Some(k as f64 * 0.5),
                events,
                ..Default::default()
            };
            let mut out = ctx.run_ui(input, |ui| {
                let r = ui.button("Pause");
                at = r.rect.center();
                if r.clicked() {
                    clicks += 1;
                }
            });
            out.textures_delta.clear();
        }
        assert_eq!(clicks, 1, "the click that came with its move was lost");
    }
}
