//! The OSC address space (docs/sources.md#osc) byte by byte, TUIO cursors, live
//! parameters, and what Pure Data and Max actually send.

use phyxel::Marker;
use phyxel_io::frame::{Invalid, MarkerFrame, Stream};
use phyxel_io::wire::osc::{encode_frame, OscEvent, OscReader};
use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};

/// `#bundle`, immediate time tag, `/phyxel/frame 5`, `/phyxel/marker 3 1.0 2.0`.
fn bundle_bytes() -> Vec<u8> {
    let mut b = Vec::new();
    b.extend(b"#bundle\0");
    b.extend([0, 0, 0, 0, 0, 0, 0, 1]); // time tag "immediately"
    b.extend(24u32.to_be_bytes());
    b.extend(b"/phyxel/frame\0\0\0"); // 13 bytes + 3 nulls: a multiple of 4
    b.extend(b",i\0\0");
    b.extend(5i32.to_be_bytes());
    b.extend(36u32.to_be_bytes());
    b.extend(b"/phyxel/marker\0\0");
    b.extend(b",iff\0\0\0\0");
    b.extend(3i32.to_be_bytes());
    b.extend(1.0f32.to_be_bytes());
    b.extend(2.0f32.to_be_bytes());
    b
}

fn read(reader: &mut OscReader, bytes: &[u8]) -> Vec<Result<OscEvent, Invalid>> {
    let mut out = Vec::new();
    reader.datagram(bytes, &mut out);
    out
}

fn frame(markers: Vec<Marker>, number: Option<u32>) -> Result<OscEvent, Invalid> {
    Ok(OscEvent::Frame(MarkerFrame::new(number, markers)))
}

fn unit() -> OscReader {
    OscReader::new(([0.0, 0.0], [1.0, 1.0]))
}

fn msg(addr: &str, args: Vec<OscType>) -> OscPacket {
    OscPacket::Message(OscMessage { addr: addr.into(), args })
}

fn bytes(p: &OscPacket) -> Vec<u8> {
    rosc::encoder::encode(p).unwrap()
}

#[test]
fn a_bundle_is_a_frame_byte_for_byte() {
    assert_eq!(encode_frame(5, &[Marker::new_2d(3, 1.0, 2.0)], false), bundle_bytes());
    assert_eq!(read(&mut unit(), &bundle_bytes()), vec![frame(vec![Marker::new_2d(3, 1.0, 2.0)], Some(5))]);
}

#[test]
fn large_frames_travel_as_one_blob() {
    let ms: Vec<Marker> = (0..1500).map(|k| Marker::new_3d(k, k as f32, -(k as f32), 0.5)).collect();
    let b = encode_frame(9, &ms, true);
    assert!(b.len() < 65_507, "fits one UDP datagram");
    assert_eq!(read(&mut unit(), &b), vec![frame(ms, Some(9))]);
}

#[test]
fn bare_messages_as_pure_data_sends_them() {
    let mut r = unit();
    // Pd sends every number as a float, ids included
    let f = |v: f32| OscType::Float(v);
    assert!(read(&mut r, &bytes(&msg("/phyxel/frame", vec![f(1.0)]))).is_empty());
    assert!(read(&mut r, &bytes(&msg("/phyxel/marker", vec![f(2.0), f(0.5), f(0.25)]))).is_empty());
    assert!(read(&mut r, &bytes(&msg("/phyxel/marker", vec![f(4.0), f(1.5), f(1.25), f(0.1)]))).is_empty());
    // the next frame closes this one
    let out = read(&mut r, &bytes(&msg("/phyxel/frame", vec![f(2.0)])));
    assert_eq!(out, vec![frame(vec![Marker::new_2d(2, 0.5, 0.25), Marker::new_3d(4, 1.5, 1.25, 0.1)], Some(1))]);
    // a fractional id is refused, the frame with it too
    read(&mut r, &bytes(&msg("/phyxel/marker", vec![f(2.5), f(0.0), f(0.0)])));
    let out = read(&mut r, &bytes(&msg("/phyxel/frame", vec![f(3.0)])));
    assert_eq!(out, vec![Err(Invalid::BadArguments)]);
}

#[test]
fn tuio_cursors_map_onto_the_grid_north_up() {
    let mut r = OscReader::new(([10.0, 20.0], [4.0, 2.0]));
    let s = |v: &str| OscType::String(v.into());
    let b = OscPacket::Bundle(OscBundle {
        timetag: OscTime { seconds: 0, fractional: 1 },
        content: vec![
            msg("/tuio/2Dcur", vec![s("source"), s("table@10.0.0.2")]),
            msg("/tuio/2Dcur", vec![s("alive"), OscType::Int(7), OscType::Int(9)]),
            msg(
                "/tuio/2Dcur",
                vec![
                    s("set"),
                    OscType::Int(7),
                    OscType::Float(0.25),
                    OscType::Float(0.0),
                    0.0f32.into(),
                    0.0f32.into(),
                    0.0f32.into(),
                ],
            ),
            msg("/tuio/2Dcur", vec![s("set"), OscType::Int(9), OscType::Float(1.0), OscType::Float(0.5)]),
            msg("/tuio/2Dcur", vec![s("fseq"), OscType::Int(100)]),
        ],
    });
    let out = read(&mut r, &bytes(&b));
    let tuio = |ms: Vec<Marker>, n: u32| Ok(OscEvent::Frame(MarkerFrame::new(Some(n), ms).in_stream(Stream::Tuio)));
    assert_eq!(out, vec![tuio(vec![Marker::new_2d(7, 11.0, 22.0), Marker::new_2d(9, 14.0, 21.0)], 100)]);
    // cursor 9 lifted: only 7 is alive; its position is remembered
    let b = OscPacket::Bundle(OscBundle {
        timetag: OscTime { seconds: 0, fractional: 1 },
        content: vec![
            msg("/tuio/2Dcur", vec![s("alive"), OscType::Int(7)]),
            msg("/tuio/2Dcur", vec![s("fseq"), OscType::Int(101)]),
        ],
    });
    assert_eq!(read(&mut r, &bytes(&b)), vec![tuio(vec![Marker::new_2d(7, 11.0, 22.0)], 101)]);
}

/// A negative marker id is refused, as the CSV reader refuses it, rather
/// than wrapped into 4294967293; ids beyond an int32 travel as int64.
#[test]
fn negative_marker_ids_are_refused_and_large_ones_round_trip() {
    let mut r = unit();
    let b = OscPacket::Bundle(OscBundle {
        timetag: OscTime { seconds: 0, fractional: 1 },
        content: vec![
            msg("/phyxel/frame", vec![OscType::Int(1)]),
            msg("/phyxel/marker", vec![OscType::Int(-3), OscType::Float(1.0), OscType::Float(2.0)]),
        ],
    });
    assert_eq!(read(&mut r, &bytes(&b)), vec![Err(Invalid::BadArguments)]);
    let big = vec![Marker::new_2d(3_000_000_000, 1.0, 2.0)];
    assert_eq!(read(&mut r, &encode_frame(7, &big, false)), vec![frame(big, Some(7))]);
}

#[test]
fn parameters_and_refusals() {
    let mut r = unit();
    let out = read(&mut r, &bytes(&msg("/phyxel/param/ground/stiffness", vec![OscType::Float(250.0)])));
    assert_eq!(out, vec![Ok(OscEvent::Param { name: "ground.stiffness".into(), value: 250.0 })]);
    let out = read(&mut r, &bytes(&msg("/phyxel/param/ground.stiffness", vec![OscType::String("x".into())])));
    assert_eq!(out, vec![Err(Invalid::BadArguments)]);
    assert_eq!(read(&mut r, &bytes(&msg("/other/thing", vec![]))), vec![Err(Invalid::UnknownAddress)]);
    assert_eq!(read(&mut r, b"not osc at all"), vec![Err(Invalid::MalformedOsc)]);
    // a non-finite coordinate refuses the whole frame
    let b = encode_frame(1, &[Marker::new_2d(1, f32::INFINITY, 0.0)], false);
    assert_eq!(read(&mut r, &b), vec![Err(Invalid::NonFinite)]);
    let b = encode_frame(1, &[Marker::new_2d(1, 0.0, 0.0), Marker::new_2d(1, 1.0, 0.0)], false);
    assert_eq!(read(&mut r, &b), vec![Err(Invalid::DuplicateId)]);
}

#[test]
fn a_gesture_point_is_a_frame_of_one_marker() {
    let mut r = unit();
    let out = read(
        &mut r,
        &bytes(&msg("/phyxel/gesture", vec![OscType::Float(0.5), OscType::Float(0.25), OscType::Float(0.1)])),
    );
    assert_eq!(out, vec![frame(vec![Marker::new_3d(0, 0.5, 0.25, 0.1)], None)]);
    let out = read(&mut r, &bytes(&msg("/phyxel/gesture", vec![OscType::Float(0.5)])));
    assert_eq!(out, vec![Err(Invalid::BadArguments)]);
}

/// A marker with every parameter of its own (radius, stiffness, viscosity, flattening).
fn with_params(m: Marker) -> Marker {
    Marker { radius: Some(0.03), stiffness: Some(250.0), viscosity: Some(0.5), flattening: Some(0.25), ..m }
}

#[test]
fn marker_parameters_travel_as_named_pairs() {
    let ms = vec![with_params(Marker::new_2d(1, 0.5, 0.25)), Marker::new_2d(2, 0.1, 0.2)];
    assert_eq!(read(&mut unit(), &encode_frame(4, &ms, false)), vec![frame(ms.clone(), Some(4))]);
    // as Pure Data sends them: bare messages, every number a float, any order
    let mut r = unit();
    let args = vec![
        OscType::Float(7.0),
        OscType::Float(0.5),
        OscType::Float(0.25),
        OscType::String("flattening".into()),
        OscType::Float(0.5),
        OscType::String("radius".into()),
        OscType::Int(2),
    ];
    read(&mut r, &bytes(&msg("/phyxel/frame", vec![OscType::Float(1.0)])));
    read(&mut r, &bytes(&msg("/phyxel/marker", args)));
    let out = read(&mut r, &bytes(&msg("/phyxel/frame", vec![OscType::Float(2.0)])));
    let want = Marker { flattening: Some(0.5), radius: Some(2.0), ..Marker::new_2d(7, 0.5, 0.25) };
    assert_eq!(out, vec![frame(vec![want], Some(1))]);
}

#[test]
fn marker_parameters_travel_in_a_blob_with_a_layout() {
    let mut ms: Vec<Marker> = (0..1200).map(|k| Marker::new_2d(k, k as f32, 1.0)).collect();
    ms[3] = with_params(Marker::new_3d(3, 3.0, 1.0, 0.75));
    ms[9].stiffness = Some(1e4);
    let b = encode_frame(2, &ms, true);
    assert!(b.len() < 65_507, "fits one UDP datagram");
    assert_eq!(read(&mut unit(), &b), vec![frame(ms, Some(2))], "2D markers stay 2D, absent parameters absent");
    // a layout written by hand: id x y radius
    let mut blob = Vec::new();
    for w in [5u32.to_be_bytes(), 1f32.to_be_bytes(), 2f32.to_be_bytes(), 0.5f32.to_be_bytes()] {
        blob.extend(w);
    }
    let p = msg("/phyxel/markers", vec![OscType::Blob(blob.clone()), OscType::String("x, y, radius".into())]);
    assert_eq!(read(&mut unit(), &bytes(&p)), vec![frame(vec![Marker::new_2d(5, 1.0, 2.0).with_radius(0.5)], None)]);
    for (layout, why) in
        [("x,y,size", Invalid::BadParameter), ("y,x,z", Invalid::BadArguments), ("x,y,z,z", Invalid::BadArguments)]
    {
        let p = msg("/phyxel/markers", vec![OscType::Blob(blob.clone()), OscType::String(layout.into())]);
        assert_eq!(read(&mut unit(), &bytes(&p)), vec![Err(why)], "{layout}");
    }
}

#[test]
fn invalid_marker_parameters_refuse_the_frame() {
    let cases: Vec<(Vec<OscType>, Invalid)> = vec![
        (vec![OscType::String("radius".into()), OscType::Float(-1.0)], Invalid::BadParameter),
        (vec![OscType::String("flattening".into()), OscType::Float(0.0)], Invalid::BadParameter),
        (vec![OscType::String("stiffness".into()), OscType::Double(f64::NAN)], Invalid::BadParameter),
        (vec![OscType::String("viscosity".into()), OscType::Float(-0.1)], Invalid::BadParameter),
        (vec![OscType::String("colour".into()), OscType::Float(1.0)], Invalid::BadParameter),
        (
            vec![
                OscType::String("radius".into()),
                OscType::Float(1.0),
                OscType::String("radius".into()),
                OscType::Float(2.0),
            ],
            Invalid::BadParameter,
        ),
        (vec![OscType::String("radius".into())], Invalid::BadArguments),
        (vec![OscType::String("radius".into()), OscType::String("big".into())], Invalid::BadArguments),
    ];
    for (extra, why) in cases {
        let mut args = vec![OscType::Int(1), OscType::Float(0.5), OscType::Float(0.5)];
        args.extend(extra.clone());
        let p = OscPacket::Bundle(OscBundle {
            timetag: OscTime { seconds: 0, fractional: 1 },
            content: vec![msg("/phyxel/frame", vec![OscType::Int(1)]), msg("/phyxel/marker", args)],
        });
        assert_eq!(read(&mut unit(), &bytes(&p)), vec![Err(why)], "{extra:?}");
    }
}
