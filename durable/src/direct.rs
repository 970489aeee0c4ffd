//! The writer of large outputs (spectral EXRs, their downloads): buffered like `BufWriter`, but on
//! Linux its whole 8 MiB pieces go to the file with `O_DIRECT`, around the page cache. A 4096²
//! spectral EXR is 2 GB and a 16384² one tens of GB: copying them into the page cache costs as much
//! CPU as compressing them on a virtual machine whose freed memory goes back to the host, and
//! evicts everything else cached.
//!
//! `O_DIRECT` needs aligned buffers, lengths and file offsets, so only whole pieces are written
//! that way, from an aligned buffer, at offsets that are multiples of the piece. The first seek
//! (an EXR writer's seek back to its offset tables, at the end), a flush or [`DirectWriter::finish`]
//! writes what is pending through the page cache and turns `O_DIRECT` off for good. Where the file
//! system refuses `O_DIRECT` (tmpfs, some network file systems) the writer is a plain buffered one.

use std::fs::File;
use std::io::{Seek, SeekFrom, Write};

/// Alignment of `O_DIRECT` buffers, lengths and offsets (the largest logical block size in use).
const ALIGN: usize = 4096;

/// Bytes per direct write (a multiple of [`ALIGN`]).
const PIECE: usize = 8 << 20;

/// One piece of memory aligned for `O_DIRECT`: `PIECE` bytes at an [`ALIGN`]ed address.
struct AlignedPiece {
    /// Over-allocated by [`ALIGN`], so that `buf[start..start + PIECE]` is aligned.
    buf: Vec<u8>,
    start: usize,
}

impl AlignedPiece {
    fn new() -> AlignedPiece {
        let buf = vec![0u8; PIECE + ALIGN];
        let start = buf.as_ptr().align_offset(ALIGN).min(ALIGN);
        AlignedPiece { buf, start }
    }

    fn bytes(&self) -> &[u8] {
        &self.buf[self.start..self.start + PIECE]
    }

    fn bytes_mut(&mut self) -> &mut [u8] {
        &mut self.buf[self.start..self.start + PIECE]
    }
}

/// A buffered writer of `file` that writes whole pieces with `O_DIRECT` where it can.
pub struct DirectWriter<'f> {
    file: &'f File,
    piece: AlignedPiece,
    /// Bytes pending at the start of `piece`.
    len: usize,
    /// Whether `O_DIRECT` is set on the file.
    direct: bool,
    /// Bytes written to the file so far.
    written: u64,
}

impl<'f> DirectWriter<'f> {
    /// A writer at the start of `file` (just created, empty), with `O_DIRECT` set if allowed.
    pub fn new(file: &'f File) -> DirectWriter<'f> {
        DirectWriter {
            file,
            piece: AlignedPiece::new(),
            len: 0,
            direct: set_direct(file, true).is_ok(),
            written: 0,
        }
    }

    /// Writes what is pending and turns `O_DIRECT` off: the file is then an ordinary one.
    pub fn finish(mut self) -> std::io::Result<()> {
        self.drain()
    }

    /// Writes the pending bytes (a whole piece when `O_DIRECT` is set). If the file system
    /// refuses a direct write, the piece and everything after it go through the page cache.
    fn write_piece(&mut self) -> std::io::Result<()> {
        let piece = &self.piece.bytes()[..self.len];
        let written_direct = self.direct
            && match self.file.write_all(piece) {
                Ok(()) => true,
                Err(e) if e.kind() == std::io::ErrorKind::InvalidInput => {
                    self.direct = false;
                    set_direct(self.file, false)?;
                    // Where the piece starts, whatever part of it went through.
                    self.file.seek(SeekFrom::Start(self.written))?;
                    false
                }
                Err(e) => return Err(e),
            };
        if !written_direct {
            self.file.write_all(piece)?;
        }
        self.written += piece.len() as u64;
        self.len = 0;
        Ok(())
    }

    /// Writes everything pending through the page cache and leaves `O_DIRECT` off.
    fn drain(&mut self) -> std::io::Result<()> {
        if self.direct {
            self.direct = false;
            set_direct(self.file, false)?;
        }
        if self.len > 0 {
            self.write_piece()?;
        }
        Ok(())
    }
}

impl Write for DirectWriter<'_> {
    fn write(&mut self, data: &[u8]) -> std::io::Result<usize> {
        if self.len == PIECE {
            self.write_piece()?;
        }
        let n = data.len().min(PIECE - self.len);
        self.piece.bytes_mut()[self.len..self.len + n].copy_from_slice(&data[..n]);
        self.len += n;
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.drain()?;
        self.file.flush()
    }
}

impl Seek for DirectWriter<'_> {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        self.drain()?;
        self.file.seek(to)
    }
}

/// A buffered reader of `file` that reads whole pieces with `O_DIRECT` where it can: for
/// serving a large file once (a download of a spectral EXR just written with [`DirectWriter`])
/// without filling the page cache with it. Where a direct read is refused, it reads plainly.
pub struct DirectReader {
    file: File,
    piece: AlignedPiece,
    /// The unread bytes are `piece.bytes()[pos..end]`.
    pos: usize,
    end: usize,
    /// Whether `O_DIRECT` is set on the file.
    direct: bool,
}

impl DirectReader {
    /// A reader from the start of `file` (just opened), with `O_DIRECT` set if allowed.
    pub fn new(file: File) -> DirectReader {
        let direct = set_direct(&file, true).is_ok();
        DirectReader {
            file,
            piece: AlignedPiece::new(),
            pos: 0,
            end: 0,
            direct,
        }
    }

    /// Reads the next piece into the buffer (nothing at the end of the file). A direct read
    /// the file system refuses (or an offset left unaligned by a short read) turns `O_DIRECT`
    /// off and is retried plainly.
    fn fill(&mut self) -> std::io::Result<()> {
        use std::io::Read;
        let n = loop {
            match self.file.read(self.piece.bytes_mut()) {
                Ok(n) => break n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) if self.direct && e.kind() == std::io::ErrorKind::InvalidInput => {
                    self.direct = false;
                    set_direct(&self.file, false)?;
                }
                Err(e) => return Err(e),
            }
        };
        self.pos = 0;
        self.end = n;
        Ok(())
    }
}

impl std::io::Read for DirectReader {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        use std::io::BufRead;
        let data = self.fill_buf()?;
        let n = out.len().min(data.len());
        out[..n].copy_from_slice(&data[..n]);
        self.consume(n);
        Ok(n)
    }
}

/// The unread part of the current piece, without a copy (empty at the end of the file).
impl std::io::BufRead for DirectReader {
    fn fill_buf(&mut self) -> std::io::Result<&[u8]> {
        if self.pos == self.end {
            self.fill()?;
        }
        Ok(&self.piece.bytes()[self.pos..self.end])
    }

    fn consume(&mut self, n: usize) {
        self.pos = (self.pos + n).min(self.end);
    }
}

/// Sets or clears `O_DIRECT` on `file`.
#[cfg(target_os = "linux")]
fn set_direct(file: &File, on: bool) -> std::io::Result<()> {
    use rustix::fs::{fcntl_getfl, fcntl_setfl, OFlags};
    let flags = fcntl_getfl(file)?;
    let flags = if on {
        flags | OFlags::DIRECT
    } else {
        flags - OFlags::DIRECT
    };
    Ok(fcntl_setfl(file, flags)?)
}

/// Elsewhere the writer is a plain buffered one.
#[cfg(not(target_os = "linux"))]
fn set_direct(_: &File, on: bool) -> std::io::Result<()> {
    if on {
        Err(std::io::Error::other("no O_DIRECT here"))
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read;

    /// Pieces, a partial piece, writes of awkward sizes, a seek back and an overwrite: the file
    /// holds exactly what a plain file would, and the direct reader reads it back.
    #[test]
    fn writes_what_a_plain_file_would() {
        let dir = std::env::temp_dir().join(format!("durable-direct-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("out.bin");
        let total = 2 * PIECE + 12_345;
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let data: Vec<u8> = (0..total)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                state as u8
            })
            .collect();
        let file = File::create(&path).expect("create");
        let mut w = DirectWriter::new(&file);
        let started_direct = w.direct;
        let mut at = 0;
        for size in [1usize, 4095, 4097, PIECE - 3, 7, PIECE + 100]
            .into_iter()
            .cycle()
        {
            if at == total {
                break;
            }
            let n = size.min(total - at);
            w.write_all(&data[at..at + n]).expect("write");
            at += n;
        }
        assert_eq!(w.seek(SeekFrom::Start(100)).expect("seek"), 100);
        w.write_all(b"sixteen bytes!!!").expect("overwrite");
        w.finish().expect("finish");
        drop(file);
        let mut want = data;
        want[100..116].copy_from_slice(b"sixteen bytes!!!");
        let mut got = vec![];
        File::open(&path)
            .expect("open")
            .read_to_end(&mut got)
            .expect("read");
        assert!(got == want, "{} bytes against {}", got.len(), want.len());
        // Read back through the direct reader in reads of awkward sizes.
        let mut r = DirectReader::new(File::open(&path).expect("open"));
        let mut back = vec![];
        let mut piece = vec![0u8; 3 * ALIGN + 5];
        loop {
            let n = r.read(&mut piece).expect("read");
            if n == 0 {
                break;
            }
            back.extend_from_slice(&piece[..n]);
        }
        assert!(
            back == want,
            "read back {} bytes of {}",
            back.len(),
            want.len()
        );
        println!("O_DIRECT at the start: {started_direct}");
        std::fs::remove_dir_all(&dir).expect("clean up");
    }
}
