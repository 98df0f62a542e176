//! The uniform and storage structs are written twice, in Rust and in WGSL:
//! these test helpers hold the two to one layout (names, offsets, size),
//! with WGSL's own layout as naga computes it.

/// The members (name, offset) and size of struct `name` in WGSL `source`.
pub fn wgsl(source: &str, name: &str) -> (Vec<(String, u32)>, u32) {
    let module = naga::front::wgsl::parse_str(source).unwrap_or_else(|e| panic!("{}", e.emit_to_string(source)));
    for (_, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                return (members.iter().map(|m| (m.name.clone().unwrap_or_default(), m.offset)).collect(), *span);
            }
        }
    }
    panic!("no struct {name} in the shader");
}

/// `(name, offset)` of each named field of a `#[repr(C)]` struct, and its size.
macro_rules! rust_layout {
    ($t:ty; $($f:ident),* $(,)?) => {{
        let fields: Vec<(String, u32)> =
            vec![$((stringify!($f).to_string(), std::mem::offset_of!($t, $f) as u32)),*];
        (fields, std::mem::size_of::<$t>() as u32)
    }};
}
pub(crate) use rust_layout;

/// Assert that the two layouts are one: the same members in the same order
/// at the same offsets, and the same size (a Rust field left out of the
/// list shows as a size mismatch).
pub fn assert_same(rust: (Vec<(String, u32)>, u32), wgsl: (Vec<(String, u32)>, u32), what: &str) {
    assert_eq!(rust.0, wgsl.0, "{what}: members and offsets, Rust (left) against WGSL (right)");
    assert_eq!(rust.1, wgsl.1, "{what}: size, Rust (left) against WGSL (right)");
}
