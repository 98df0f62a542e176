//! Frame numbers: gaps count lost frames, an older frame than the last one
//! taken is dropped, the u32 wraps around, and a sender that restarts from
//! a much lower number is followed rather than ignored forever.

/// How far back a frame number may be and still be a late frame rather than a restart.
pub const REORDER_WINDOW: u32 = 1024;
/// A forward jump larger than this is a restart too, not millions of losses.
pub const RESTART_JUMP: u32 = 1 << 20;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Take it; `lost` frames were skipped before it.
    Take { lost: u32 },
    /// Older than (or the same as) the last frame taken: drop it.
    Late,
    /// The sender started again: take it, count nothing lost.
    Restart,
}

#[derive(Debug, Clone, Default)]
pub struct Sequence {
    last: Option<u32>,
}

impl Sequence {
    pub fn judge(&mut self, number: u32) -> Verdict {
        let Some(last) = self.last else {
            self.last = Some(number);
            return Verdict::Take { lost: 0 };
        };
        let ahead = number.wrapping_sub(last);
        let behind = last.wrapping_sub(number);
        let v = if ahead != 0 && ahead <= RESTART_JUMP {
            Verdict::Take { lost: ahead - 1 }
        } else if behind <= REORDER_WINDOW {
            return Verdict::Late;
        } else {
            Verdict::Restart
        };
        self.last = Some(number);
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_late_frames_wrap_and_restart() {
        let mut s = Sequence::default();
        assert_eq!(s.judge(10), Verdict::Take { lost: 0 });
        assert_eq!(s.judge(11), Verdict::Take { lost: 0 });
        assert_eq!(s.judge(14), Verdict::Take { lost: 2 });
        assert_eq!(s.judge(12), Verdict::Late);
        assert_eq!(s.judge(14), Verdict::Late);
        let mut w = Sequence::default();
        w.judge(u32::MAX - 1);
        assert_eq!(w.judge(u32::MAX), Verdict::Take { lost: 0 });
        assert_eq!(w.judge(1), Verdict::Take { lost: 1 });
        let mut r = Sequence::default();
        r.judge(500_000);
        assert_eq!(r.judge(0), Verdict::Restart);
        assert_eq!(r.judge(1), Verdict::Take { lost: 0 });
    }
}
