//! The paper's UDP frame and its byte-stream form: any bytes, no panic.
#![no_main]
use libfuzzer_sys::fuzz_target;
use phyxel_io::wire::stream::StreamReader;
use phyxel_io::wire::udp::{decode, ByteOrder};

fuzz_target!(|data: &[u8]| {
    for order in [ByteOrder::Auto, ByteOrder::Little, ByteOrder::Big] {
        let _ = decode(data, order);
        let mut s = StreamReader::new(order);
        for chunk in data.chunks(13) {
            s.push(chunk);
            while s.next_item().is_some() {}
        }
    }
});
