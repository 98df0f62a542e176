//! Property tests of every decoder: arbitrary bytes never panic, and each
//! malformed class of docs/sources.md is recognised as itself.
//!
//! The quick run is part of the test suite; the long run (our fuzzing, see
//! the README) is the same file with more cases:
//! `PROPTEST_CASES=200000 cargo test --release -p phyxel-io --test suite fuzz::`.

use std::io::Cursor;

use phyxel::Marker;
use phyxel_io::frame::Invalid;
use phyxel_io::wire::gms::{GmsReader, GmsWriter, Header};
use phyxel_io::wire::osc::{encode_frame, OscReader};
use phyxel_io::wire::stream::{StreamItem, StreamReader};
use phyxel_io::wire::udp::{decode, encode, ByteOrder};
use proptest::prelude::*;

fn markers(three_d: bool) -> impl Strategy<Value = Vec<Marker>> {
    prop::collection::btree_map(any::<u32>(), (-1e6f32..1e6, -1e6f32..1e6, -10f32..10.0), 1..40).prop_map(move |m| {
        m.into_iter()
            .map(|(id, (x, y, z))| if three_d { Marker::new_3d(id, x, y, z) } else { Marker::new_2d(id, x, y) })
            .collect()
    })
}

fn gms_file() -> Vec<u8> {
    let names: Vec<String> = (0..3).map(|k| format!("m{k}")).collect();
    let mut w = GmsWriter::new(Cursor::new(Vec::new()), &Header::for_markers("f", 60.0, &names, true)).unwrap();
    for f in 0..4 {
        w.write_tracks(&[f as f32; 9]).unwrap();
    }
    w.finish().unwrap().into_inner()
}

proptest! {
    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        for order in [ByteOrder::Auto, ByteOrder::Little, ByteOrder::Big] {
            let _ = decode(&bytes, order);
            let mut s = StreamReader::new(order);
            for chunk in bytes.chunks(7) {
                s.push(chunk);
                while s.next_item().is_some() {}
            }
        }
        let mut osc = OscReader::new(([0.0, 0.0], [1.0, 1.0]));
        let mut out = Vec::new();
        osc.datagram(&bytes, &mut out);
        if let Ok(mut r) = GmsReader::new(Cursor::new(bytes.clone())) {
            let mut m = Vec::new();
            for i in 0..r.frame_count().min(100) {
                let _ = r.read_markers(i, &mut m);
            }
        }
    }

    #[test]
    fn corrupted_gms_files_never_panic(flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
                                      cut in any::<prop::sample::Index>()) {
        let mut b = gms_file();
        for (at, v) in flips {
            let i = at.index(b.len());
            b[i] = v;
        }
        b.truncate(cut.index(b.len() + 1));
        if let Ok(mut r) = GmsReader::new(Cursor::new(b)) {
            let mut m = Vec::new();
            for i in 0..r.frame_count().min(100) {
                let _ = r.read_markers(i, &mut m);
            }
        }
    }

    #[test]
    fn corrupted_osc_never_panics(ms in markers(false), flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6)) {
        let mut b = encode_frame(1, &ms, false);
        for (at, v) in flips {
            let i = at.index(b.len());
            b[i] = v;
        }
        let mut out = Vec::new();
        OscReader::new(([0.0, 0.0], [1.0, 1.0])).datagram(&b, &mut out);
    }

    #[test]
    fn valid_frames_round_trip(ms in markers(true), three_d in any::<bool>(), big in any::<bool>(), n in any::<u32>()) {
        let mut b = Vec::new();
        encode(n, &ms, three_d, big, &mut b);
        let f = decode(&b, ByteOrder::Auto).unwrap();
        prop_assert_eq!(f.number, Some(n));
        let expect: Vec<Marker> = ms.iter().map(|m| if three_d { *m } else { Marker::new_2d(m.id, m.x, m.y) }).collect();
        prop_assert_eq!(&f.markers, &expect);
        // and on a stream, between noise
        let mut s = StreamReader::new(ByteOrder::Auto);
        s.push(&[0x00, 0x11]);
        s.push(&b);
        let mut got = None;
        while let Some(item) = s.next_item() {
            if let StreamItem::Frame(f) = item { got = Some(f); }
        }
        prop_assert_eq!(got.map(|f| f.markers), Some(expect));
    }

    #[test]
    fn each_malformed_class_is_itself(ms in markers(false), class in 0usize..5, k in any::<prop::sample::Index>(), junk in any::<u32>()) {
        let mut b = Vec::new();
        let mut ms = ms;
        let i = k.index(ms.len());
        let expect = match class {
            0 => { b.clear(); encode(0, &ms, false, false, &mut b); b.truncate(i % 12); Invalid::Truncated }
            1 => {
                encode(0, &ms, false, false, &mut b);
                let flag = if junk >= 0xFFFF_FFFE || junk.swap_bytes() >= 0xFFFF_FFFE { 0x1234_5678 } else { junk };
                b[..4].copy_from_slice(&flag.to_le_bytes());
                Invalid::BadFlag
            }
            2 => { encode(0, &ms, false, false, &mut b); b.extend(junk.to_le_bytes()); Invalid::LengthMismatch }
            3 => { ms[i].y = f32::NAN; encode(0, &ms, false, false, &mut b); Invalid::NonFinite }
            _ => {
                prop_assume!(ms.len() > 1);
                let j = (i + 1) % ms.len();
                ms[j].id = ms[i].id;
                encode(0, &ms, false, false, &mut b);
                Invalid::DuplicateId
            }
        };
        prop_assert_eq!(decode(&b, ByteOrder::Auto), Err(expect));
    }
}

/// The hostile cases of docs/sources.md#on-a-show-network, as the fuzz
/// targets start from them (data/fuzz-seeds/, written by scripts/fuzz-seeds).
fn seeds(target: &str) -> Vec<(String, Vec<u8>)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/fuzz-seeds").join(target);
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| {
            let p = e.unwrap().path();
            (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap())
        })
        .collect();
    out.sort();
    out
}

fn osc_outcomes(bytes: &[u8]) -> Vec<Result<(), Invalid>> {
    let mut out = Vec::new();
    OscReader::new(([0.0, 0.0], [1.0, 1.0])).datagram(bytes, &mut out);
    out.into_iter().map(|e| e.map(|_| ())).collect()
}

/// Each seed, as it is, is refused by its own counter (or read in bounds).
#[test]
fn the_hostile_seeds_are_refused_as_themselves() {
    for (name, b) in seeds("osc") {
        let got = osc_outcomes(&b);
        match name.as_str() {
            "nested-3000-deep" => assert_eq!(got, [Err(Invalid::TooDeep)], "{name}"),
            "bundle-size-past-end" => assert_eq!(got, [Err(Invalid::MalformedOsc)], "{name}"),
            // parameter changes are events here; the source bounds them per packet
            "params-1200" => assert_eq!(got.len(), 1200, "{name}"),
            _ => assert!(got.len() <= 1500, "{name}: {} events", got.len()),
        }
    }
    for (name, b) in seeds("udp") {
        let r = decode(&b, ByteOrder::Auto);
        match name.as_str() {
            "one-marker" => assert!(r.is_ok(), "{name}"),
            _ => assert_eq!(r.err(), Some(Invalid::LengthMismatch), "{name}"),
        }
    }
    for (name, b) in seeds("gms") {
        let r = GmsReader::new(Cursor::new(b));
        match name.as_str() {
            "chunk-past-end" => assert!(r.err().unwrap().to_string().contains("past the end"), "{name}"),
            // 24 bytes of 12-byte frames are in the file, not the 4 GB declared
            _ => assert_eq!(r.unwrap().frame_count(), 2, "{name}: the frames the file holds"),
        }
    }
}

proptest! {
    /// The seeds, mutated, never panic (what the fuzz targets do, where no
    /// nightly toolchain runs them).
    #[test]
    fn mutated_hostile_seeds_never_panic(pick in any::<prop::sample::Index>(),
                                          flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
                                          cut in any::<prop::sample::Index>()) {
        let all: Vec<(&str, Vec<u8>)> = ["osc", "udp", "gms"].iter().flat_map(|t| seeds(t).into_iter().map(move |(_, b)| (*t, b))).collect();
        let (target, mut b) = all[pick.index(all.len())].clone();
        for (at, v) in flips {
            let i = at.index(b.len());
            b[i] = v;
        }
        b.truncate(cut.index(b.len() + 1).max(b.len() / 2));
        match target {
            "osc" => { osc_outcomes(&b); }
            "udp" => {
                let _ = decode(&b, ByteOrder::Auto);
                let mut s = StreamReader::new(ByteOrder::Auto);
                s.push(&b);
                while s.next_item().is_some() {}
            }
            _ => {
                if let Ok(mut r) = GmsReader::new(Cursor::new(b)) {
                    let mut m = Vec::new();
                    for i in 0..r.frame_count().min(100) {
                        let _ = r.read_markers(i, &mut m);
                    }
                }
            }
        }
    }
}
