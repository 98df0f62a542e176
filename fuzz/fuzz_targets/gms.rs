//! GMS files: any bytes, no panic, no unbounded allocation.
#![no_main]
use libfuzzer_sys::fuzz_target;
use phyxel_io::wire::gms::GmsReader;

fuzz_target!(|data: &[u8]| {
    if let Ok(mut r) = GmsReader::new(std::io::Cursor::new(data)) {
        let mut m = Vec::new();
        for i in 0..r.frame_count().min(64) {
            let _ = r.read_markers(i, &mut m);
        }
    }
});
