//! Sources being started off the window's thread: an upstream scene builds
//! its bodies, a port is bound, a file is read, while the window and the
//! simulation go on. Each start is shown as "starting…" until it is ready,
//! failed or was cancelled. Apart from [`crate::core::Core`] (which needs a
//! GPU device) so that the states are tested on their own.

use std::sync::mpsc::{Receiver, TryRecvError};
use std::time::Instant;

use phyxel::markers::MarkerSource;
use phyxel_session::{SourceHandle, SourceKind};

/// What opening a source gives: the markers' source and its handle.
pub type Opened = anyhow::Result<(Box<dyn MarkerSource + Send>, SourceHandle)>;

/// A source opening on its own thread.
pub struct Starting {
    pub key: u32,
    pub kind: SourceKind,
    rx: Receiver<Opened>,
    pub since: Instant,
}

/// The starts under way, in the order they were asked for.
#[derive(Default)]
pub struct Starter {
    list: Vec<Starting>,
}

impl Starter {
    /// Open a source with `open` on a thread of its own, under `key`.
    pub fn start(
        &mut self,
        key: u32,
        kind: SourceKind,
        open: impl FnOnce() -> Opened + Send + 'static,
    ) -> Result<(), String> {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::Builder::new()
            .name("phyxel-source-start".into())
            .spawn(move || {
                // a start cancelled meanwhile has no receiver: its result is dropped
                let _ = tx.send(open());
            })
            .map_err(|e| format!("{}: cannot start a thread: {e}", kind.describe()))?;
        self.list.push(Starting { key, kind, rx, since: Instant::now() });
        Ok(())
    }

    /// Stop waiting for the start under `key` (what it opens is dropped).
    pub fn cancel(&mut self, key: u32) {
        self.list.retain(|s| s.key != key);
    }

    pub fn iter(&self) -> std::slice::Iter<'_, Starting> {
        self.list.iter()
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// The starts that ended since the last call, taken off the list, each
    /// with what it gave (a start whose thread died says so).
    pub fn finished(&mut self) -> Vec<(Starting, Opened)> {
        let mut done = Vec::new();
        let mut k = 0;
        while k < self.list.len() {
            let result = match self.list[k].rx.try_recv() {
                Ok(r) => r,
                Err(TryRecvError::Empty) => {
                    k += 1;
                    continue;
                }
                Err(TryRecvError::Disconnected) => Err(anyhow::anyhow!("its start-up thread stopped")),
            };
            done.push((self.list.remove(k), result));
        }
        done
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc::{channel, Sender};
    use std::time::Duration;

    /// A start that waits for the test's word, then opens `kind` as the app
    /// does (the model's paths, a port).
    fn held(starter: &mut Starter, key: u32, kind: SourceKind) -> Sender<()> {
        let (go, wait) = channel::<()>();
        let model = phyxel::model::presets::built_in("ripples").unwrap();
        let k = kind.clone();
        starter
            .start(key, kind, move || {
                wait.recv().map_err(|_| anyhow::anyhow!("the test went away"))?;
                phyxel_session::sources::open(&k, &model, &Default::default())
            })
            .unwrap();
        go
    }

    /// The starts that end within a few seconds, polled as the app polls them.
    fn settle(starter: &mut Starter, want: usize) -> Vec<(Starting, Opened)> {
        let t0 = Instant::now();
        let mut done = Vec::new();
        while done.len() < want && t0.elapsed() < Duration::from_secs(5) {
            done.extend(starter.finished());
            std::thread::sleep(Duration::from_millis(2));
        }
        done
    }

    #[test]
    fn a_start_is_shown_as_starting_until_it_is_ready_and_nothing_waits_for_it() {
        let mut s = Starter::default();
        let go = held(&mut s, 3, SourceKind::Script);
        // the caller is not held: the start is listed, and polling returns at once
        let t0 = Instant::now();
        assert!(s.finished().is_empty());
        assert!(t0.elapsed() < Duration::from_secs(1));
        let listed: Vec<u32> = s.iter().map(|st| st.key).collect();
        assert_eq!(listed, vec![3]);
        go.send(()).unwrap();
        let done = settle(&mut s, 1);
        assert_eq!(done.len(), 1);
        assert_eq!(done[0].0.key, 3);
        assert!(done[0].1.is_ok(), "{:?}", done[0].1.as_ref().err());
        assert!(s.is_empty(), "a ready source leaves the starting list");
    }

    #[test]
    fn a_port_in_use_is_an_error_that_names_it_and_the_other_starts_go_on() {
        let taken = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let address = taken.local_addr().unwrap().to_string();
        let mut s = Starter::default();
        let bad = held(&mut s, 0, SourceKind::udp(&address));
        let good = held(&mut s, 1, SourceKind::Script);
        bad.send(()).unwrap();
        let done = settle(&mut s, 1);
        assert_eq!(done.len(), 1);
        assert_eq!(done[0].0.key, 0);
        let err = format!("{:#}", done[0].1.as_ref().err().expect("the failure is given back"));
        assert!(err.contains(&address), "the error names the address: {err}");
        // the other is still starting, then ready
        assert_eq!(s.iter().map(|st| st.key).collect::<Vec<_>>(), vec![1]);
        good.send(()).unwrap();
        let done = settle(&mut s, 1);
        assert!(done[0].1.is_ok());
    }

    #[test]
    fn a_cancelled_start_is_dropped_and_a_dead_thread_is_an_error() {
        let mut s = Starter::default();
        let go = held(&mut s, 5, SourceKind::Script);
        s.cancel(5);
        assert!(s.is_empty());
        // the thread may still finish: nothing comes of it
        let _ = go.send(());
        std::thread::sleep(Duration::from_millis(20));
        assert!(s.finished().is_empty());

        s.start(6, SourceKind::Script, || panic!("an opener that panics")).unwrap();
        let done = settle(&mut s, 1);
        let err = done[0].1.as_ref().err().expect("a dead thread is an error");
        assert!(err.to_string().contains("start-up thread stopped"), "{err}");
    }
}
