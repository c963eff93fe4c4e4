//! Reading a user's text file (a configuration, a study file) with a bound on what is read.
//!
//! A regular file larger than the bound is refused by its size before anything is read;
//! anything else (`/dev/stdin` on a pipe, a device such as `/dev/zero`, a named FIFO) is read up
//! to the bound plus one byte, so no input costs more memory than the bound. A FIFO is opened
//! without waiting for a writer (`O_NONBLOCK`, then blocking reads): one that has no writer
//! reads as nothing, which is refused rather than taken as an empty (all-defaults) file.

use std::fs;
use std::io::{self, Read};
use std::path::Path;

/// Why [`read_text`] gave no text.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TextError {
    /// The file could not be opened or read, or is no UTF-8 text.
    #[error(transparent)]
    Io(#[from] io::Error),
    /// The file has more than the bound.
    #[error("{bytes} bytes or more, more than the {limit} allowed")]
    TooLarge {
        /// Its size; for what is not a regular file, the bytes read before giving up (the
        /// bound plus one).
        bytes: u64,
        /// The bound.
        limit: u64,
    },
}

/// The text of `path`, at most `limit` bytes (see the module docs).
///
/// # Errors
/// [`TextError::TooLarge`] past the bound; [`TextError::Io`] when the file cannot be opened or
/// read, is a directory, is not UTF-8, or is not a regular file and gives nothing to read.
pub fn read_text(path: &Path, limit: u64) -> Result<String, TextError> {
    let file = open_without_waiting(path).map_err(TextError::Io)?;
    let meta = file.metadata().map_err(TextError::Io)?;
    if meta.is_dir() {
        return Err(TextError::Io(io::Error::new(
            io::ErrorKind::InvalidInput,
            "is a directory, not a file",
        )));
    }
    if meta.is_file() && meta.len() > limit {
        return Err(TextError::TooLarge {
            bytes: meta.len(),
            limit,
        });
    }
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(TextError::Io)?;
    let read = bytes.len() as u64;
    if read > limit {
        return Err(TextError::TooLarge { bytes: read, limit });
    }
    if read == 0 && !meta.is_file() {
        return Err(TextError::Io(io::Error::new(
            io::ErrorKind::UnexpectedEof,
            "is not a regular file and gave nothing to read (a FIFO without a writer?)",
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        TextError::Io(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("is not UTF-8 text ({e})"),
        ))
    })
}

/// Opens `path` for reading without blocking on a FIFO that has no writer; reads from the
/// returned file block as usual.
#[cfg(unix)]
fn open_without_waiting(path: &Path) -> io::Result<fs::File> {
    use std::os::fd::AsRawFd;
    use std::os::unix::fs::OpenOptionsExt;
    let file = fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)?;
    let fd = file.as_raw_fd();
    // SAFETY: fcntl(2) on a descriptor this function owns, with integer arguments only.
    let flags = unsafe { libc::fcntl(fd, libc::F_GETFL) };
    if flags < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: as above.
    if unsafe { libc::fcntl(fd, libc::F_SETFL, flags & !libc::O_NONBLOCK) } < 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(file)
}

#[cfg(not(unix))]
fn open_without_waiting(path: &Path) -> io::Result<fs::File> {
    fs::File::open(path)
}
