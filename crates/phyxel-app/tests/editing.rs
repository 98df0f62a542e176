//! The app's edits as a user makes them, on its state (no window): undo and
//! redo, a parameter back to its default, the grid resized by a corner.

use phyxel_app::state::{AppState, Edit};

fn applied(e: Edit) {
    assert!(matches!(e, Edit::Applied(_)), "{e:?}");
}

#[test]
fn undo_and_redo_walk_the_edits_and_a_drag_is_one_step() {
    let mut s = AppState::new("ripples").unwrap();
    let k0 = s.param("neighbours.stiffness");
    // a drag: many edits of one key in quick succession
    for k in 1..=10 {
        applied(s.set_param("neighbours.stiffness", k0 * (1.0 + 0.01 * k as f64)));
    }
    applied(s.set_param("markers.radius", s.param("markers.radius") * 1.5));
    let r1 = s.param("markers.radius");
    applied(s.undo().unwrap());
    assert_ne!(s.param("markers.radius"), r1, "the radius is back");
    assert_eq!(s.param("neighbours.stiffness"), k0 * 1.1, "the drag's end stays");
    applied(s.undo().unwrap());
    assert_eq!(s.param("neighbours.stiffness"), k0, "the whole drag undone at once");
    assert!(s.undo().is_none(), "nothing before the preset");
    applied(s.redo().unwrap());
    applied(s.redo().unwrap());
    assert_eq!((s.param("neighbours.stiffness"), s.param("markers.radius")), (k0 * 1.1, r1));
    assert!(s.redo().is_none());
    // a new edit after an undo drops what could be redone
    applied(s.undo().unwrap());
    applied(s.set_param("ground.stiffness", s.param("ground.stiffness") * 1.1));
    assert!(s.redo().is_none());
    // a new preset starts a new history
    s.load_preset("lake-boats").unwrap();
    assert!(s.undo().is_none());
}

#[test]
fn a_parameter_goes_back_to_the_presets_value() {
    let mut s = AppState::new("ripples").unwrap();
    let v = s.param("ground.stiffness");
    applied(s.set_param("ground.stiffness", v * 3.0));
    assert_eq!(s.default_param("ground.stiffness"), v);
    applied(s.reset_param("ground.stiffness"));
    assert_eq!(s.param("ground.stiffness"), v);
    applied(s.undo().unwrap());
    assert_eq!(s.param("ground.stiffness"), v * 3.0, "a reset is an edit like any other");
}

#[test]
fn an_unstable_edit_confirmed_can_be_undone() {
    let mut s = AppState::new("ripples").unwrap();
    let k = s.param("neighbours.stiffness");
    assert!(matches!(s.set_param("neighbours.stiffness", 1e9), Edit::Unstable(_)));
    applied(s.apply_pending().unwrap());
    assert!(!s.stability.is_stable());
    applied(s.undo().unwrap());
    assert_eq!(s.param("neighbours.stiffness"), k);
    assert!(s.stability.is_stable());
}

#[test]
fn a_corner_handle_resizes_with_the_opposite_corner_fixed() {
    let mut s = AppState::new("ripples").unwrap();
    let (o, e) = (s.model.grid.origin, s.model.grid.extent());
    let far = [o[0] + e[0], o[1] + e[1]];
    // corner 0 (the origin's) dragged to halfway along the diagonal: the far corner stays
    applied(s.resize_grid_from(0, [o[0] + 0.5 * e[0], o[1] + 0.5 * e[1]]));
    let (o2, e2) = (s.model.grid.origin, s.model.grid.extent());
    assert!((o2[0] + e2[0] - far[0]).abs() < 1e-5 && (o2[1] + e2[1] - far[1]).abs() < 1e-5, "{o2:?} {e2:?}");
    assert!((e2[0] - 0.5 * e[0]).abs() < 1e-5 && (e2[1] - 0.5 * e[1]).abs() < 1e-5);
    // corner 2 (the far one) dragged out: the origin stays
    applied(s.resize_grid_from(2, [o2[0] + 2.0 * e2[0], o2[1] + 2.0 * e2[1]]));
    assert_eq!(s.model.grid.origin, o2);
    assert!((s.model.grid.extent()[0] - 2.0 * e2[0]).abs() < 1e-5);
    // corner 1 (x far, y near): the origin's y and the far x stay put
    let (o3, e3) = (s.model.grid.origin, s.model.grid.extent());
    applied(s.resize_grid_from(1, [o3[0] + 0.75 * e3[0], o3[1] + 0.25 * e3[1]]));
    let (o4, e4) = (s.model.grid.origin, s.model.grid.extent());
    assert!((o4[0] - o3[0]).abs() < 1e-5, "the opposite corner (3) keeps its x");
    assert!((o4[1] + e4[1] - (o3[1] + e3[1])).abs() < 1e-5, "and its y");
    assert!(e4[0] < e3[0]);
    // and one undo step per drag
    applied(s.undo().unwrap());
    assert_eq!(s.model.grid.extent(), e, "the resizes, one key in quick succession, undo together");
}

/// A source's mapping is undone in its turn with the model's edits, and
/// an edit of a source removed since is passed over.
#[test]
fn mapping_edits_take_their_turn_in_the_history() {
    use phyxel_app::history::{Change, History};
    use phyxel_io::source::{SourceSpec, Transport};
    let model = AppState::new("ripples").unwrap().model;
    let spec = |scale: f32| {
        let mut s = SourceSpec::new(Transport::Udp, ":9000");
        s.mapping.scale = [scale; 3];
        Box::new(s)
    };
    let mut h = History::default();
    h.record("ground.stiffness", Change::Model(Box::new(model.clone())));
    h.record("udp :9000 mapping", Change::Mapping { key: 3, spec: spec(1.0) });
    h.record("udp :9001 mapping", Change::Mapping { key: 4, spec: spec(7.0) });
    // the present: source 3 at scale 2, source 4 removed since
    let now = |c: &Change| match c {
        Change::Model(_) => Some(Change::Model(Box::new(model.clone()))),
        Change::Mapping { key: 3, .. } => Some(Change::Mapping { key: 3, spec: spec(2.0) }),
        Change::Mapping { .. } => None,
    };
    let (what, c) = h.undo(now).unwrap();
    assert_eq!(what, "udp :9000 mapping", "the removed source's edit is passed over");
    assert_eq!(c, Change::Mapping { key: 3, spec: spec(1.0) });
    assert_eq!(h.can_undo(), Some("ground.stiffness"));
    let (_, c) = h.redo(now).unwrap();
    assert_eq!(c, Change::Mapping { key: 3, spec: spec(2.0) }, "redo gives the mapping as it was");
}
