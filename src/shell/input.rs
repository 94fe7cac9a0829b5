//! Reading the text files a user names (sweep files, map files, plans): regular files of
//! UTF-8 text, refused with a message that says what the path is instead.

use std::path::Path;

use crate::Error;

/// The text of `path`, a `what` (`sweep file`, `map file`, `plan file`). A path that is not
/// a regular file — a directory, a FIFO that would block forever, a device — and a file that
/// is not UTF-8 text are refused before anything is read or written.
pub fn read_text(path: &Path, what: &'static str) -> Result<String, Error> {
    let meta = std::fs::metadata(path).map_err(|e| Error::read(path, e))?;
    if !meta.is_file() {
        let kind = if meta.is_dir() {
            "a directory"
        } else {
            "not a regular file (a FIFO, socket or device)"
        };
        return Err(Error::read(
            path,
            std::io::Error::other(format!("it is {kind}, not a {what}")),
        ));
    }
    let bytes = std::fs::read(path).map_err(|e| Error::read(path, e))?;
    String::from_utf8(bytes).map_err(|e| Error::NotText {
        path: path.to_path_buf(),
        what,
        offset: e.utf8_error().valid_up_to(),
    })
}
