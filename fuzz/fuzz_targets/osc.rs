//! OSC packets (phyxel addresses, TUIO): any bytes, no panic.
#![no_main]
use libfuzzer_sys::fuzz_target;
use phyxel_io::wire::osc::OscReader;

fuzz_target!(|data: &[u8]| {
    let mut r = OscReader::new(([0.0, 0.0], [1.0, 1.0]));
    let mut out = Vec::new();
    r.datagram(data, &mut out);
});
