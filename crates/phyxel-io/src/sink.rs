//! Outgoing transports of live output (the policy — what goes out, how
//! often — is the session's): a TCP stream written by a thread of its own,
//! so that a slow reader never holds the simulation, and the shared-memory
//! field another process maps. Sending never waits.

use std::net::{TcpStream, ToSocketAddrs};
use std::path::{Path, PathBuf};
use std::sync::atomic::{fence, AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::Duration;

/// A TCP output's writer thread: frames offered are written in order; at
/// most a few wait, the rest are dropped.
pub struct TcpSender {
    queue: Option<SyncSender<Vec<u8>>>,
    connected: Arc<AtomicBool>,
    failed: Arc<AtomicU64>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl TcpSender {
    /// A sender to `addr` (connected on its own thread, again every second after a failure).
    pub fn start(addr: String) -> TcpSender {
        let (tx, rx) = sync_channel::<Vec<u8>>(8);
        let connected = Arc::new(AtomicBool::new(false));
        let failed = Arc::new(AtomicU64::new(0));
        let (c, f) = (connected.clone(), failed.clone());
        let thread = std::thread::Builder::new()
            .name("phyxel-tcp-out".into())
            .spawn(move || {
                use std::io::Write;
                let mut stream: Option<TcpStream> = None;
                let mut last_try = None::<std::time::Instant>;
                while let Ok(frame) = rx.recv() {
                    if stream.is_none() && last_try.is_none_or(|t| t.elapsed() >= Duration::from_secs(1)) {
                        last_try = Some(std::time::Instant::now());
                        stream = addr
                            .to_socket_addrs()
                            .ok()
                            .and_then(|mut a| a.next())
                            .and_then(|a| TcpStream::connect_timeout(&a, Duration::from_millis(500)).ok());
                        if let Some(s) = &stream {
                            let _ = s.set_nodelay(true);
                        }
                        c.store(stream.is_some(), Ordering::Relaxed);
                    }
                    match stream.as_mut() {
                        Some(s) => {
                            if s.write_all(&frame).is_err() {
                                stream = None;
                                c.store(false, Ordering::Relaxed);
                                f.fetch_add(1, Ordering::Relaxed);
                            }
                        }
                        None => {
                            f.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                }
            })
            .expect("cannot start the TCP output's thread");
        TcpSender { queue: Some(tx), connected, failed, thread: Some(thread) }
    }

    /// Whether a reader is connected now.
    pub fn connected(&self) -> bool {
        self.connected.load(Ordering::Relaxed)
    }

    /// Frames that could not be written (no reader, or the stream broke).
    pub fn failed(&self) -> u64 {
        self.failed.load(Ordering::Relaxed)
    }

    /// Hand a frame to the thread; false when it is behind (dropped).
    pub fn offer(&self, frame: Vec<u8>) -> bool {
        match self.queue.as_ref().map(|q| q.try_send(frame)) {
            Some(Ok(())) => true,
            Some(Err(TrySendError::Full(_))) | Some(Err(TrySendError::Disconnected(_))) | None => false,
        }
    }
}

impl Drop for TcpSender {
    fn drop(&mut self) {
        self.queue = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The shared-memory field (docs/output.md#shared-memory---shm-name): a 64-byte
/// header, then `width × height` little-endian f32, the deformation in
/// metres, row-major.
///
/// | offset | type | |
/// |---|---|---|
/// | 0 | 8 bytes | `PHYXSHM1` |
/// | 8 | u32 | version (1) |
/// | 12 | u32 | header bytes (64) |
/// | 16 | u32 | width |
/// | 20 | u32 | height |
/// | 24 | u64 | step of the frame |
/// | 32 | f64 | model time of the frame (s) |
/// | 40 | u64 | frames written |
/// | 48 | u64 | sequence: odd while a frame is written, even when whole; written last |
/// | 56 | u64 | 0 |
///
/// A reader takes the sequence, copies, and takes it again: the copy is
/// whole when both are the same even number (a seqlock). The writer never
/// waits for a reader.
pub struct Shm {
    path: PathBuf,
    map: memmap2::MmapMut,
    width: usize,
    height: usize,
    frames: u64,
}

pub const SHM_MAGIC: &[u8; 8] = b"PHYXSHM1";
pub const SHM_HEADER: usize = 64;

impl Shm {
    pub fn create(path: &Path, width: usize, height: usize) -> std::io::Result<Shm> {
        let len = SHM_HEADER + 4 * width * height;
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(path)
            .map_err(|e| std::io::Error::new(e.kind(), format!("cannot create {}: {e}", path.display())))?;
        file.set_len(len as u64)?;
        // SAFETY: the file is ours, sized above; other processes only read it
        let mut map = unsafe { memmap2::MmapMut::map_mut(&file)? };
        map[..8].copy_from_slice(SHM_MAGIC);
        map[8..12].copy_from_slice(&1u32.to_le_bytes());
        map[12..16].copy_from_slice(&(SHM_HEADER as u32).to_le_bytes());
        map[16..20].copy_from_slice(&(width as u32).to_le_bytes());
        map[20..24].copy_from_slice(&(height as u32).to_le_bytes());
        Ok(Shm { path: path.to_path_buf(), map, width, height, frames: 0 })
    }

    fn seq(&self) -> &AtomicU64 {
        // SAFETY: offset 48 of a page-aligned map is 8-byte aligned, and
        // the map lives as long as `self`
        unsafe { &*(self.map.as_ptr().add(48) as *const AtomicU64) }
    }

    /// Write a frame: `values − offset`, of the output's size.
    pub fn write(&mut self, values: &[f32], offset: f32, step: u64, time: f64) {
        let seq = self.seq().load(Ordering::Relaxed);
        self.seq().store(seq + 1, Ordering::Relaxed);
        fence(Ordering::Release);
        self.frames += 1;
        self.map[24..32].copy_from_slice(&step.to_le_bytes());
        self.map[32..40].copy_from_slice(&time.to_le_bytes());
        self.map[40..48].copy_from_slice(&self.frames.to_le_bytes());
        let body = &mut self.map[SHM_HEADER..SHM_HEADER + 4 * values.len()];
        match bytemuck::try_cast_slice_mut::<u8, f32>(body) {
            // little-endian and aligned (a page-aligned map, a 64-byte header): one pass the compiler vectorises
            Ok(out) if cfg!(target_endian = "little") => {
                for (o, v) in out.iter_mut().zip(values) {
                    *o = v - offset;
                }
            }
            _ => {
                for (b, v) in body.chunks_exact_mut(4).zip(values) {
                    b.copy_from_slice(&(v - offset).to_le_bytes());
                }
            }
        }
        self.seq().store(seq + 2, Ordering::Release);
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The field's size, `[width, height]`.
    pub fn size(&self) -> [usize; 2] {
        [self.width, self.height]
    }
}

impl Drop for Shm {
    fn drop(&mut self) {
        // the file is the run's: gone with it, as shared memory is
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shared_field_reads_back_whole() {
        let p = std::env::temp_dir().join(format!("phyxel-shm-test-{}", std::process::id()));
        let mut s = Shm::create(&p, 3, 2).unwrap();
        s.write(&[1.5, 2.5, 3.5, 4.5, 5.5, 6.5], 0.5, 40, 0.04);
        let b = std::fs::read(&p).unwrap();
        assert_eq!(&b[..8], SHM_MAGIC);
        assert_eq!(u64::from_le_bytes(b[48..56].try_into().unwrap()), 2, "even: whole");
        assert_eq!(u64::from_le_bytes(b[24..32].try_into().unwrap()), 40);
        let v: Vec<f32> = b[64..].chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
        assert_eq!(v, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        drop(s);
        assert!(!p.exists(), "the file goes with the run");
    }
}
