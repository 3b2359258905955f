//! Writing result files: atomically (a temporary file in the same directory, then a rename),
//! so an interrupted run never leaves a truncated file under the final name. The temporary
//! files of this process are known ([`remove_pending`]), so an interrupt handler can remove
//! them too (a killed process leaves them, under hidden names).

use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::Context;

/// The temporary files of this process not yet committed or removed.
static PENDING: Mutex<BTreeSet<PathBuf>> = Mutex::new(BTreeSet::new());

fn pending() -> std::sync::MutexGuard<'static, BTreeSet<PathBuf>> {
    // The set stays consistent even if a holder panicked: every operation is one call.
    PENDING.lock().unwrap_or_else(|e| e.into_inner())
}

/// Removes every temporary file this process is writing (for an interrupt handler: what is
/// being written is then given up) and returns how many there were.
pub fn remove_pending() -> usize {
    let mut files = pending();
    for tmp in files.iter() {
        let _ = std::fs::remove_file(tmp);
    }
    let n = files.len();
    files.clear();
    n
}

/// A file being written under a temporary name beside its final one (hidden, named after it
/// and this process). [`commit`](Self::commit) syncs it and renames it to the final name;
/// dropped uncommitted, it is removed.
#[derive(Debug)]
pub struct PendingFile {
    tmp: PathBuf,
    path: PathBuf,
    committed: bool,
}

impl PendingFile {
    /// Reserves `path`: creates its directory and the temporary file.
    pub fn create(path: &Path) -> anyhow::Result<(Self, std::fs::File)> {
        let pending = Self::reserve(path)?;
        let file = std::fs::File::create(&pending.tmp)
            .with_context(|| format!("cannot create {}", pending.tmp.display()))?;
        Ok((pending, file))
    }

    /// Reserves `path` without opening the temporary file (for writers that open it by path).
    pub fn reserve(path: &Path) -> anyhow::Result<Self> {
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the directory {} for {name}", dir.display()))?;
        let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
        pending().insert(tmp.clone());
        Ok(Self {
            tmp,
            path: path.to_path_buf(),
            committed: false,
        })
    }

    /// The temporary file's path.
    pub fn tmp(&self) -> &Path {
        &self.tmp
    }

    /// Syncs the temporary file to disk and renames it to the final name.
    pub fn commit(mut self) -> anyhow::Result<PathBuf> {
        std::fs::File::open(&self.tmp)
            .and_then(|f| f.sync_all())
            .with_context(|| format!("cannot write {}", self.tmp.display()))?;
        std::fs::rename(&self.tmp, &self.path).with_context(|| {
            format!(
                "cannot rename {} to {}",
                self.tmp.display(),
                self.path.display()
            )
        })?;
        self.committed = true;
        pending().remove(&self.tmp);
        Ok(std::mem::take(&mut self.path))
    }
}

impl Drop for PendingFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
            pending().remove(&self.tmp);
        }
    }
}

/// Writes `bytes` to `path`, creating its directory; the file appears whole or not at all.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    // `write_atomic_with` names the file in the error.
    write_atomic_with(path, |tmp| {
        Ok(std::fs::File::create(tmp).and_then(|mut f| f.write_all(bytes))?)
    })
}

/// Lets `write` fill a temporary file beside `path`, then renames it to `path`; on error the
/// temporary file is removed and `path` is untouched.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&Path) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let pending = PendingFile::reserve(path)?;
    write(pending.tmp()).with_context(|| format!("cannot write {}", path.display()))?;
    pending.commit()?;
    Ok(())
}
