//! GMS files byte by byte (docs/sources.md#gms-motion-files), the writer against the reader, and the
//! reader's tolerance.

use std::io::Cursor;

use phyxel::Marker;
use phyxel_io::wire::gms::{ChannelKind, DataType, Dimension, GmsError, GmsReader, GmsWriter, Header};

/// A whole file, one marker "m1" (xy, position), two frames, float32, written
/// by hand so that every byte is accounted for.
fn tiny_file() -> Vec<u8> {
    let mut f = Vec::new();
    f.extend(b"FORM");
    f.extend(0u32.to_be_bytes()); // patched below: file length − 8
    f.extend(b"GMS ");
    // VERS: size 4, versNum 1, subVersNum 0
    f.extend(b"VERS");
    f.extend(4u32.to_be_bytes());
    f.extend(1u16.to_be_bytes());
    f.extend(0u16.to_be_bytes());
    // SCEN: nameLen 3 "lab", nbFrame 2, freq 100.0, dataType 1 (float32), scale 1.0, blockSize 0
    f.extend(b"SCEN");
    f.extend((2 + 3 + 4 + 8 + 2 + 8 + 4u32).to_be_bytes()); // 31: odd, so one pad byte follows
    f.extend(3u16.to_be_bytes());
    f.extend(b"lab");
    f.extend(2u32.to_be_bytes());
    f.extend(100.0f64.to_be_bytes());
    f.extend(1u16.to_be_bytes());
    f.extend(1.0f64.to_be_bytes());
    f.extend(0u32.to_be_bytes());
    f.push(0); // IFF pad
               // UNIT: nameLen 4 "body"
    f.extend(b"UNIT");
    f.extend(6u32.to_be_bytes());
    f.extend(4u16.to_be_bytes());
    f.extend(b"body");
    // CHAN: nameLen 2 "m1", dimension 4 (xy), type 0 (position)
    f.extend(b"CHAN");
    f.extend(8u32.to_be_bytes());
    f.extend(2u16.to_be_bytes());
    f.extend(b"m1");
    f.extend(4u16.to_be_bytes());
    f.extend(0u16.to_be_bytes());
    // FRAM: 2 frames × 2 tracks × 4 bytes
    f.extend(b"FRAM");
    f.extend(16u32.to_be_bytes());
    for v in [1.0f32, 2.0, 1.5, 2.5] {
        f.extend(v.to_be_bytes());
    }
    let n = (f.len() - 8) as u32;
    f[4..8].copy_from_slice(&n.to_be_bytes());
    f
}

#[test]
fn the_documented_file_reads_as_documented() {
    let bytes = tiny_file();
    assert_eq!(bytes.len(), 12 + 12 + 40 + 14 + 16 + 24);
    let mut r = GmsReader::new(Cursor::new(bytes)).unwrap();
    assert!(r.warnings().is_empty(), "{:?}", r.warnings());
    let s = r.header().clone();
    assert_eq!((s.version, s.name.as_str(), s.frames, s.freq), ((1, 0), "lab", 2, 100.0));
    assert_eq!((s.data_type, s.scale, s.block_size), (DataType::Float32, 1.0, 0));
    assert_eq!(s.units.len(), 1);
    assert_eq!(s.units[0].name, "body");
    assert_eq!(s.units[0].channels[0].dimension, Dimension::XY);
    assert_eq!(s.units[0].channels[0].kind, ChannelKind::Position);
    assert_eq!(r.frame_count(), 2);
    let mut m = Vec::new();
    r.read_markers(1, &mut m).unwrap();
    assert_eq!(m, vec![Marker::new_2d(0, 1.5, 2.5)]);
    r.read_markers(0, &mut m).unwrap(); // seek back
    assert_eq!(m, vec![Marker::new_2d(0, 1.0, 2.0)]);
}

#[test]
fn the_writer_writes_the_documented_bytes() {
    let mut scene = Header::for_markers("lab", 100.0, &["m1".to_string()], false);
    scene.units[0].name = "body".into();
    let mut w = GmsWriter::new(Cursor::new(Vec::new()), &scene).unwrap();
    w.write_tracks(&[1.0, 2.0]).unwrap();
    w.write_tracks(&[1.5, 2.5]).unwrap();
    let bytes = w.finish().unwrap().into_inner();
    assert_eq!(bytes, tiny_file());
}

#[test]
fn round_trip_3d_with_absent_markers() {
    let names: Vec<String> = (0..3).map(|k| format!("marker {k}")).collect();
    let scene = Header::for_markers("round trip", 250.0, &names, true);
    let mut w = GmsWriter::new(Cursor::new(Vec::new()), &scene).unwrap();
    let mut expect = Vec::new();
    for f in 0..50 {
        let mut v = Vec::new();
        let mut ms = Vec::new();
        for k in 0..3u32 {
            let p = [f as f32 * 0.1 + k as f32, -(f as f32) * 0.25, 0.5 * k as f32];
            // marker 2 is absent from every fifth frame
            if k == 2 && f % 5 == 0 {
                v.extend([f32::NAN; 3]);
            } else {
                v.extend(p);
                ms.push(Marker::new_3d(k, p[0], p[1], p[2]));
            }
        }
        w.write_tracks(&v).unwrap();
        expect.push(ms);
    }
    let bytes = w.finish().unwrap().into_inner();
    let mut r = GmsReader::new(Cursor::new(bytes)).unwrap();
    assert_eq!(r.frame_count(), 50);
    assert_eq!(r.header().freq, 250.0);
    let mut m = Vec::new();
    for (f, e) in expect.iter().enumerate() {
        r.read_markers(f as u64, &mut m).unwrap();
        assert_eq!(&m, e, "frame {f}");
    }
}

fn reads(bytes: Vec<u8>) -> GmsReader<Cursor<Vec<u8>>> {
    GmsReader::new(Cursor::new(bytes)).unwrap()
}

#[test]
fn tolerant_reading() {
    // the paper's spelling 'GSM '
    let mut b = tiny_file();
    b[8..12].copy_from_slice(b"GSM ");
    assert_eq!(reads(b).frame_count(), 2);
    // no pad byte after the odd SCEN chunk
    let mut b = tiny_file();
    b.remove(12 + 12 + 8 + 31);
    let n = (b.len() - 8) as u32;
    b[4..8].copy_from_slice(&n.to_be_bytes());
    assert_eq!(reads(b).frame_count(), 2);
    // an unknown chunk is skipped
    let mut b = tiny_file();
    let at = 12 + 12;
    let extra = [b"XTRA".as_slice(), &3u32.to_be_bytes(), &[7, 7, 7, 0]].concat();
    b.splice(at..at, extra);
    assert_eq!(reads(b).frame_count(), 2);
    // FRAM cut short mid-frame: the complete frame is read, with a warning
    let mut b = tiny_file();
    b.truncate(b.len() - 5);
    let r = reads(b);
    assert_eq!(r.frame_count(), 1);
    assert!(!r.warnings().is_empty());
}

#[test]
fn a_killed_recording_reads_to_its_last_complete_frame() {
    // the header was synced after 1 frame, then 2 more and half a frame were written
    let scene = Header::for_markers("rec", 100.0, &["a".to_string()], false);
    let mut w = GmsWriter::new(Cursor::new(Vec::new()), &scene).unwrap();
    w.write_tracks(&[1.0, 1.0]).unwrap();
    w.sync().unwrap();
    w.write_tracks(&[2.0, 2.0]).unwrap();
    w.write_tracks(&[3.0, 3.0]).unwrap();
    let mut bytes = w.into_inner_unsynced().unwrap().into_inner();
    bytes.extend([0x40, 0x80]);
    let mut r = reads(bytes);
    assert_eq!(r.frame_count(), 3, "{:?}", r.warnings());
    let mut m = Vec::new();
    r.read_markers(2, &mut m).unwrap();
    assert_eq!(m, vec![Marker::new_2d(0, 3.0, 3.0)]);
}

#[test]
fn errors_name_the_offset_and_what_was_expected() {
    let e = GmsReader::new(Cursor::new(b"RIFF\0\0\0\0WAVE".to_vec())).err().unwrap().to_string();
    assert!(e.contains("byte 0") && e.contains("FORM"), "{e}");
    let mut b = tiny_file();
    b[8..12].copy_from_slice(b"AIFF");
    let e = GmsReader::new(Cursor::new(b)).err().unwrap().to_string();
    assert!(e.contains("byte 8") && e.contains("GMS"), "{e}");
    // dataType 9 at its offset: 12 (FORM) + 12 (VERS) + 8 (SCEN header) + 2 + 3 + 4 + 8
    let mut b = tiny_file();
    let at = 12 + 12 + 8 + 2 + 3 + 4 + 8;
    b[at..at + 2].copy_from_slice(&9u16.to_be_bytes());
    let e = GmsReader::new(Cursor::new(b)).err().unwrap();
    assert!(matches!(e, GmsError::Format { offset, .. } if offset == at as u64), "{e}");
    assert!(e.to_string().contains("dataType"), "{e}");
    // a chunk larger than the file
    let mut b = tiny_file();
    b[12 + 4..12 + 8].copy_from_slice(&1000u32.to_be_bytes());
    let e = GmsReader::new(Cursor::new(b)).err().unwrap().to_string();
    assert!(e.contains("byte 16") && e.contains("VERS"), "{e}");
}

#[test]
fn marker_parameters_are_tracks_named_after_their_marker() {
    let names = vec!["a".to_string(), "b".to_string()];
    let scene = Header::for_markers("params", 100.0, &names, false).with_parameters();
    let c: Vec<(&str, Dimension)> = scene.units[0].channels.iter().map(|c| (c.name.as_str(), c.dimension)).collect();
    assert_eq!(
        c[..5],
        [
            ("a", Dimension::XY),
            ("a/radius", Dimension::X),
            ("a/stiffness", Dimension::X),
            ("a/viscosity", Dimension::X),
            ("a/flattening", Dimension::X)
        ]
    );
    assert_eq!(scene.tracks(), 12);
    let mut w = GmsWriter::new(Cursor::new(Vec::new()), &scene).unwrap();
    let nan = f32::NAN;
    // a: every parameter; b: only a radius; then a radius out of range
    w.write_tracks(&[1.0, 2.0, 0.5, 300.0, 0.25, 0.5, 3.0, 4.0, 0.75, nan, nan, nan]).unwrap();
    w.write_tracks(&[1.0, 2.0, -1.0, nan, nan, nan, 3.0, 4.0, nan, nan, nan, nan]).unwrap();
    let mut r = GmsReader::new(Cursor::new(w.finish().unwrap().into_inner())).unwrap();
    let mut m = Vec::new();
    r.read_markers(0, &mut m).unwrap();
    let a = Marker {
        stiffness: Some(300.0),
        viscosity: Some(0.25),
        flattening: Some(0.5),
        ..Marker::new_2d(0, 1.0, 2.0).with_radius(0.5)
    };
    assert_eq!(m, vec![a, Marker::new_2d(1, 3.0, 4.0).with_radius(0.75)]);
    r.read_markers(1, &mut m).unwrap();
    assert_eq!(m, vec![Marker::new_2d(0, 1.0, 2.0), Marker::new_2d(1, 3.0, 4.0)], "out of range: the model's values");
    assert_eq!(r.refused_parameters(), 1);
}

#[test]
fn a_recording_keeps_what_markers_send_of_their_own() {
    let dir = std::env::temp_dir().join(format!("phyxel-gms-params-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("take.gms");
    let t = std::time::Instant::now();
    let mut rec = phyxel_io::record::Recorder::new(&path, 2, Some(100.0)).unwrap();
    let first = vec![Marker { stiffness: Some(50.0), ..Marker::new_2d(4, 0.5, 0.5) }, Marker::new_2d(9, 1.0, 1.0)];
    rec.push(&first, t).unwrap();
    let second = vec![Marker::new_2d(9, 1.0, 1.5).with_radius(0.125)];
    rec.push(&second, t).unwrap();
    assert_eq!(rec.finish().unwrap(), 2);
    let mut r = GmsReader::open(&path).unwrap();
    let mut m = Vec::new();
    r.read_markers(0, &mut m).unwrap();
    let ids: Vec<_> = m.iter().map(|m| (m.stiffness, m.radius)).collect();
    assert_eq!(ids, vec![(Some(50.0), None), (None, None)]);
    r.read_markers(1, &mut m).unwrap();
    assert_eq!(m.iter().map(|m| m.radius).collect::<Vec<_>>(), vec![Some(0.125)]);
    // without parameters in the first frame, later ones are counted, not written
    let mut rec = phyxel_io::record::Recorder::new(&path, 2, Some(100.0)).unwrap();
    rec.push(&[Marker::new_2d(1, 0.0, 0.0)], t).unwrap();
    rec.push(&second, t).unwrap();
    assert_eq!(rec.unrecorded_params, 1);
    rec.finish().unwrap();
    std::fs::remove_dir_all(&dir).ok();
}
