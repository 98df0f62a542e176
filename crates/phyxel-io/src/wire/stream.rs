//! The marker frame on a byte stream (TCP, a serial line): the same frames
//! back to back, with no datagram to delimit them. The reader finds each
//! frame by its flag word and resynchronises on the next flag after
//! anything that does not parse.

use super::udp::{decode_records, ByteOrder, FLAG_2D, FLAG_3D, HEADER, MAX_MARKERS};
use crate::frame::{Invalid, MarkerFrame};

/// Bytes in, frames out.
#[derive(Debug, Default)]
pub struct StreamReader {
    buf: Vec<u8>,
    /// Start of the unread bytes in `buf`.
    start: usize,
    order: ByteOrder,
}

/// What the reader found next.
#[derive(Debug, PartialEq)]
pub enum StreamItem {
    Frame(MarkerFrame),
    /// A frame that did not parse, or bytes skipped (`Invalid::Resync`, with how many).
    Invalid(Invalid, usize),
}

impl StreamReader {
    pub fn new(order: ByteOrder) -> StreamReader {
        StreamReader { order, ..StreamReader::default() }
    }

    pub fn push(&mut self, bytes: &[u8]) {
        if self.start > 0 && self.start * 2 > self.buf.len() {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        self.buf.extend_from_slice(bytes);
    }

    /// The next frame or refusal, or `None` when more bytes are needed.
    pub fn next_item(&mut self) -> Option<StreamItem> {
        let b = &self.buf[self.start..];
        // find a flag word at any byte offset
        let Some(p) = (0..b.len().saturating_sub(3)).find(|&p| is_flag(&b[p..p + 4])) else {
            // keep the last 3 bytes: they may begin a flag
            let skip = b.len().saturating_sub(3);
            if skip > 0 {
                self.start += skip;
                return Some(StreamItem::Invalid(Invalid::Resync, skip));
            }
            return None;
        };
        if p > 0 {
            self.start += p;
            return Some(StreamItem::Invalid(Invalid::Resync, p));
        }
        if b.len() < HEADER {
            return None;
        }
        let Some((n, three_d, big)) = self.header(b) else {
            // a flag-like word whose N is impossible: not a frame start
            self.start += 1;
            return Some(StreamItem::Invalid(Invalid::LengthMismatch, 1));
        };
        let len = HEADER + n * if three_d { 16 } else { 12 };
        if b.len() < len {
            return None;
        }
        match decode_records(&b[..len], n, three_d, big) {
            Ok(f) => {
                self.start += len;
                Some(StreamItem::Frame(f))
            }
            Err(e) => {
                // maybe a false flag inside data: look again one byte on
                self.start += 1;
                Some(StreamItem::Invalid(e, 1))
            }
        }
    }

    /// `(N, 3D, big-endian)` of a header at the start of `b`.
    fn header(&self, b: &[u8]) -> Option<(usize, bool, bool)> {
        let orders: &[bool] = match self.order {
            ByteOrder::Auto => &[false, true],
            ByteOrder::Little => &[false],
            ByteOrder::Big => &[true],
        };
        orders.iter().find_map(|&big| {
            let w = |k: usize| {
                let a = [b[4 * k], b[4 * k + 1], b[4 * k + 2], b[4 * k + 3]];
                if big {
                    u32::from_be_bytes(a)
                } else {
                    u32::from_le_bytes(a)
                }
            };
            let three_d = match w(0) {
                FLAG_2D => false,
                FLAG_3D => true,
                _ => return None,
            };
            let n = w(1) as usize;
            (n <= MAX_MARKERS).then_some((n, three_d, big))
        })
    }
}

fn is_flag(w: &[u8]) -> bool {
    let le = u32::from_le_bytes([w[0], w[1], w[2], w[3]]);
    let be = u32::from_be_bytes([w[0], w[1], w[2], w[3]]);
    le == FLAG_2D || le == FLAG_3D || be == FLAG_3D
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::udp::encode;
    use phyxel::Marker;

    #[test]
    fn frames_split_anywhere_and_garbage_between() {
        let mut a = Vec::new();
        let mut b = Vec::new();
        encode(1, &[Marker::new_2d(1, 1.0, 2.0)], false, false, &mut a);
        encode(2, &[Marker::new_3d(5, 1.0, 2.0, 3.0)], true, true, &mut b);
        let mut bytes = vec![1, 2, 3, 4, 5];
        bytes.extend(&a);
        bytes.extend([9, 9]);
        bytes.extend(&b);
        for cut in 0..bytes.len() {
            let mut r = StreamReader::new(ByteOrder::Auto);
            let mut frames = Vec::new();
            let mut skipped = 0;
            for part in [&bytes[..cut], &bytes[cut..]] {
                r.push(part);
                while let Some(item) = r.next_item() {
                    match item {
                        StreamItem::Frame(f) => frames.push(f.number),
                        StreamItem::Invalid(_, n) => skipped += n,
                    }
                }
            }
            assert_eq!(frames, vec![Some(1), Some(2)], "cut at {cut}");
            assert_eq!(skipped, 7, "cut at {cut}");
        }
    }
}
