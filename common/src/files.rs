//! How every program of the system writes and reads a file. A write never goes through a symbolic
//! link planted where the file goes, nor over a path that is not a regular file (a FIFO, a device,
//! a directory); a read takes only a regular file, up to a bound. Neither waits on a FIFO. A
//! refusal is one line.
//!
//! The last component is opened with `O_NOFOLLOW`, so a link there cannot be followed between the
//! check and the open; `write_atomic` and `rename` check the path they replace and then rename over
//! it, which replaces a path but never writes through it.

use std::fs::{File, OpenOptions};
use std::io::{Error, ErrorKind, Result, Write};
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::Path;

// Every error of this module names its path once, first: callers add no path of their own.

/// Creates `path`, or truncates it if it is a regular file.
pub fn create(path: &Path) -> Result<File> {
    named(path, open(path, OpenOptions::new().write(true).create(true).truncate(true)))
}

/// Opens `path` to append to, creating it if absent.
pub fn append(path: &Path) -> Result<File> {
    named(path, open(path, OpenOptions::new().append(true).create(true)))
}

/// Opens `path` to read and write without truncating it, creating it if absent (a lock file).
pub fn open_lock(path: &Path) -> Result<File> {
    named(path, open(path, OpenOptions::new().read(true).write(true).create(true).truncate(false)))
}

/// Writes `bytes` to `path` via a temporary sibling and a rename: a reader sees the old file or
/// the new one, never a part.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let file_name = path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{file_name}.tmp-{}", std::process::id()));
    let result = (|| {
        target(path)?;
        // A leftover of this pid's (or a link planted under its name) goes; the new one is exclusive.
        let _ = std::fs::remove_file(&tmp);
        let mut f = open(&tmp, OpenOptions::new().write(true).create_new(true))?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    named(path, result)
}

/// Renames the regular file `from` to `to`, refusing if either is a link or anything but a
/// regular file (moving a planted link would carry it to where the program writes next).
pub fn rename(from: &Path, to: &Path) -> Result<()> {
    named(from, target(from))?;
    named(to, target(to).and_then(|_| std::fs::rename(from, to)))
}

/// Removes the regular file `path` if it is there; refuses a link or anything but a regular file
/// (the program would write its own file where it stood).
pub fn remove(path: &Path) -> Result<()> {
    let removed = target(path).and_then(|_| match std::fs::remove_file(path) {
        Err(e) if e.kind() == ErrorKind::NotFound => Ok(()),
        r => r,
    });
    named(path, removed)
}

/// Creates the directory `path` (and its parents) where the program keeps its own files; refuses
/// if `path` exists as a link or as anything but a directory.
pub fn create_dir(path: &Path) -> Result<()> {
    let made = match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_dir() => Ok(()),
        Ok(m) => Err(refusal(&m.file_type())),
        Err(e) if e.kind() == ErrorKind::NotFound => std::fs::create_dir_all(path),
        Err(e) => Err(e),
    };
    named(path, made)
}

/// The bound on a text file the programs read whole (configs, metrics, summaries, CSV and JSON):
/// a thesis stage's metrics.jsonl is ~1 MB.
pub const MAX_TEXT_BYTES: u64 = 1 << 30;

/// The bound on any other file read whole (checkpoints: ~6 MB at the thesis's sizes).
pub const MAX_FILE_BYTES: u64 = 16 << 30;

// Reads name no path in their errors: every caller says which file it was reading.

/// The bytes of the regular file `path`, refused if it is larger than `max`: a file's size never
/// sizes more than the bound its reader sets, and a FIFO or device is refused, not waited on.
pub fn read_at_most(path: &Path, max: u64) -> Result<Vec<u8>> {
    let bytes = read_regular(path, max.saturating_add(1))?;
    if bytes.len() as u64 > max {
        let e = format!("larger than the {max} bytes this file may hold; refusing to read it");
        return Err(Error::new(ErrorKind::InvalidData, e));
    }
    Ok(bytes)
}

/// The first `limit` bytes (or fewer) of the regular file `path`.
pub fn read_prefix(path: &Path, limit: u64) -> Result<Vec<u8>> {
    read_regular(path, limit)
}

/// A regular file's bytes, at most `MAX_FILE_BYTES`.
pub fn read(path: impl AsRef<Path>) -> Result<Vec<u8>> {
    read_at_most(path.as_ref(), MAX_FILE_BYTES)
}

/// A regular file's text, at most `MAX_TEXT_BYTES`.
pub fn read_text(path: impl AsRef<Path>) -> Result<String> {
    String::from_utf8(read_at_most(path.as_ref(), MAX_TEXT_BYTES)?)
        .map_err(|_| Error::new(ErrorKind::InvalidData, "not UTF-8 text"))
}

fn read_regular(path: &Path, limit: u64) -> Result<Vec<u8>> {
    use std::io::Read;
    // O_NONBLOCK: a FIFO is refused below instead of waiting for a writer.
    let file = OpenOptions::new().read(true).custom_flags(libc::O_NONBLOCK).open(path)?;
    let meta = file.metadata()?;
    if !meta.file_type().is_file() {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            format!("is {}; refusing to read it", what(&meta.file_type())),
        ));
    }
    let mut bytes = Vec::with_capacity(meta.len().min(limit).min(1 << 30) as usize);
    file.take(limit).read_to_end(&mut bytes)?;
    Ok(bytes)
}

fn named<T>(path: &Path, result: Result<T>) -> Result<T> {
    result.map_err(|e| Error::new(e.kind(), format!("{}: {e}", path.display())))
}

fn target(path: &Path) -> Result<()> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_file() => Ok(()),
        Ok(m) => Err(refusal(&m.file_type())),
        Err(e) if e.kind() == ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e),
    }
}

fn open(path: &Path, options: &mut OpenOptions) -> Result<File> {
    // O_NONBLOCK: opening a FIFO for writing would otherwise wait for a reader. It changes
    // nothing for a regular file, and the open file is checked to be one below.
    let file = options.custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK).open(path).map_err(|e| {
        match std::fs::symlink_metadata(path) {
            Ok(m) if !m.file_type().is_file() => refusal(&m.file_type()),
            _ => e,
        }
    })?;
    let kind = file.metadata()?.file_type();
    if !kind.is_file() {
        return Err(refusal(&kind));
    }
    Ok(file)
}

fn refusal(kind: &std::fs::FileType) -> Error {
    Error::new(ErrorKind::InvalidInput, format!("is {}; refusing to write there", what(kind)))
}

fn what(kind: &std::fs::FileType) -> &'static str {
    if kind.is_symlink() {
        "a symbolic link"
    } else if kind.is_dir() {
        "a directory"
    } else if kind.is_fifo() {
        "a FIFO"
    } else if kind.is_socket() {
        "a socket"
    } else if kind.is_block_device() || kind.is_char_device() {
        "a device"
    } else {
        "not a regular file"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("clad-files-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn every_writer_refuses_a_planted_link_and_leaves_its_target() {
        let dir = scratch("link");
        let victim = dir.join("victim");
        std::fs::write(&victim, "keep").unwrap();
        let link = dir.join("planted");
        std::os::unix::fs::symlink(&victim, &link).unwrap();
        type Writer<'a> = Box<dyn Fn() -> Result<()> + 'a>;
        let writers: [(&str, Writer); 7] = [
            ("create", Box::new(|| create(&link).map(drop))),
            ("append", Box::new(|| append(&link).map(drop))),
            ("open_lock", Box::new(|| open_lock(&link).map(drop))),
            ("write_atomic", Box::new(|| write_atomic(&link, b"new"))),
            ("rename", Box::new(|| rename(&victim, &link))),
            ("rename from", Box::new(|| rename(&link, &dir.join("moved")))),
            ("remove", Box::new(|| remove(&link))),
        ];
        for (name, write) in writers {
            let e = write().unwrap_err();
            assert_eq!(
                e.to_string(),
                format!("{}: is a symbolic link; refusing to write there", link.display()),
                "{name}"
            );
            assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep", "{name}");
            assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink(), "{name}");
        }
        assert!(create_dir(&link).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_fifo_or_a_directory_is_refused_without_blocking() {
        let dir = scratch("fifo");
        let fifo = dir.join("fifo");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        for path in [&fifo, &dir] {
            for e in [
                create(path).map(drop).unwrap_err(),
                append(path).map(drop).unwrap_err(),
                write_atomic(path, b"x").unwrap_err(),
            ] {
                assert!(e.to_string().ends_with("; refusing to write there"), "{e}");
            }
        }
        assert_eq!(
            create(&fifo).unwrap_err().to_string(),
            format!("{}: is a FIFO; refusing to write there", fifo.display())
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn reads_are_bounded_and_refuse_fifos_without_blocking() {
        let dir = scratch("read");
        let path = dir.join("f");
        std::fs::write(&path, "12345").unwrap();
        assert_eq!(read_at_most(&path, 5).unwrap(), b"12345");
        assert_eq!(read_prefix(&path, 2).unwrap(), b"12");
        let e = "larger than the 4 bytes this file may hold; refusing to read it";
        assert_eq!(read_at_most(&path, 4).unwrap_err().to_string(), e);
        let fifo = dir.join("fifo");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        assert_eq!(read_text(&fifo).unwrap_err().to_string(), "is a FIFO; refusing to read it");
        assert_eq!(read(&dir).unwrap_err().to_string(), "is a directory; refusing to read it");
        std::fs::write(&path, [0xff, 0xfe]).unwrap();
        assert_eq!(read_text(&path).unwrap_err().to_string(), "not UTF-8 text");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn regular_files_are_written_replaced_and_appended() {
        let dir = scratch("regular");
        let path = dir.join("f");
        write_atomic(&path, b"one").unwrap();
        write_atomic(&path, b"two").unwrap();
        append(&path).unwrap().write_all(b"+").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "two+");
        create(&path).unwrap().write_all(b"3").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "3");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "no temporary file left");
        create_dir(&dir.join("a/b")).unwrap();
        create_dir(&dir.join("a/b")).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
