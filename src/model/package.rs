//! Where a URDF's mesh files are: `package://NAME/rest` resolved as the ROS tools do, `file://`
//! and relative paths as written.
//!
//! A package NAME is looked for, in order, in the scenario's `[arm] packages` folders, in
//! `ROS_PACKAGE_PATH`'s folders, under `AMENT_PREFIX_PATH`'s prefixes (`PREFIX/share/NAME`, the
//! ament index layout), and upward from the URDF's folder. A folder is package NAME when it is
//! named NAME or holds a `package.xml` whose `<name>` is NAME; a search folder holds it as
//! itself, as `NAME`, as `share/NAME`, or (as rospack crawls) up to [`CRAWL_DEPTH`] folders down.
//! Every lookup is bounded: a hostile tree cannot make it hang.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::bounds;

/// How deep below a search folder packages are crawled for.
pub const CRAWL_DEPTH: usize = 3;

/// At most this many folders are read per crawl.
const CRAWL_FOLDERS: usize = 4096;

/// A `package.xml` longer than this is not read.
const MAX_PACKAGE_XML: u64 = 1 << 20;

/// Where packages are looked for.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PackagePath {
    /// The scenario's `[arm] packages`, then `ROS_PACKAGE_PATH`'s folders.
    pub roots: Vec<PathBuf>,
    /// `AMENT_PREFIX_PATH`'s prefixes.
    pub prefixes: Vec<PathBuf>,
    /// The URDF's folder, searched upward.
    pub urdf_dir: PathBuf,
}

/// One mesh reference's resolution.
#[derive(Clone, Debug, PartialEq)]
pub enum Resolved {
    /// The file.
    Found(PathBuf),
    /// Not found: where it was looked for.
    Missing(Vec<PathBuf>),
}

impl PackagePath {
    /// The scenario's `packages` (already absolute or relative to the working folder), then
    /// the environment's.
    pub fn new(packages: Vec<PathBuf>, urdf_dir: &Path) -> Self {
        let split = |var: &str| -> Vec<PathBuf> {
            std::env::var_os(var)
                .map(|v| {
                    std::env::split_paths(&v)
                        .filter(|p| !p.as_os_str().is_empty())
                        .collect()
                })
                .unwrap_or_default()
        };
        let mut roots = packages;
        roots.extend(split("ROS_PACKAGE_PATH"));
        Self {
            roots,
            prefixes: split("AMENT_PREFIX_PATH"),
            urdf_dir: urdf_dir.to_path_buf(),
        }
    }

    /// The folder of package `name`, or the places looked in.
    pub fn package(&self, name: &str) -> Result<PathBuf, Vec<PathBuf>> {
        let mut looked = Vec::new();
        if name.is_empty() || name.contains(['/', '\\']) || name == ".." || name == "." {
            return Err(looked);
        }
        for root in &self.roots {
            looked.push(root.clone());
            let direct = [root.clone(), root.join(name), root.join("share").join(name)];
            if let Some(found) = direct.into_iter().find(|d| is_package(d, name)) {
                return Ok(found);
            }
            if let Some(found) = crawl(root, name) {
                return Ok(found);
            }
        }
        for prefix in &self.prefixes {
            let share = prefix.join("share").join(name);
            looked.push(share.clone());
            if share.is_dir() {
                return Ok(share);
            }
        }
        for dir in self.urdf_dir.ancestors().take(64) {
            looked.push(dir.to_path_buf());
            if is_package(dir, name) {
                return Ok(dir.to_path_buf());
            }
            let beside = dir.join(name);
            if is_package(&beside, name) {
                return Ok(beside);
            }
        }
        Err(looked)
    }

    /// Where the mesh `filename` of the URDF is.
    pub fn resolve(&self, filename: &str) -> Resolved {
        let candidate = if let Some(rest) = filename.strip_prefix("package://") {
            let (name, rest) = rest.split_once('/').unwrap_or((rest, ""));
            match self.package(name) {
                Ok(dir) => dir.join(rest),
                Err(looked) => return Resolved::Missing(looked),
            }
        } else if let Some(abs) = filename.strip_prefix("file://") {
            PathBuf::from(abs)
        } else {
            self.urdf_dir.join(filename)
        };
        let ok = std::fs::metadata(&candidate)
            .is_ok_and(|m| m.is_file() && m.len() <= bounds::MAX_MESH_BYTES);
        if ok {
            Resolved::Found(candidate)
        } else {
            Resolved::Missing(vec![candidate])
        }
    }

    /// Every distinct mesh of `filenames` resolved, and a note for each that is not found.
    pub fn resolve_all<'a>(
        &self,
        filenames: impl IntoIterator<Item = &'a str>,
    ) -> (BTreeMap<String, PathBuf>, Vec<String>) {
        let mut found = BTreeMap::new();
        let mut notes = Vec::new();
        let mut seen = std::collections::BTreeSet::new();
        for f in filenames {
            if !seen.insert(f.to_string()) {
                continue;
            }
            match self.resolve(f) {
                Resolved::Found(p) => {
                    found.insert(f.to_string(), p);
                }
                Resolved::Missing(looked) => {
                    let places: Vec<String> =
                        looked.iter().map(|p| p.display().to_string()).collect();
                    let hint = if f.starts_with("package://") {
                        " (name the package's folder, or a folder above it, in [arm] packages, or set ROS_PACKAGE_PATH)"
                    } else {
                        ""
                    };
                    notes.push(format!(
                        "mesh \"{f}\" not found, drawn as a stand-in; looked in {}{hint}",
                        places.join(", ")
                    ));
                }
            }
        }
        (found, notes)
    }
}

/// Whether `dir` is package `name`: named so, or its `package.xml` says so.
fn is_package(dir: &Path, name: &str) -> bool {
    if !dir.is_dir() {
        return false;
    }
    if dir.file_name().is_some_and(|n| n == name) {
        return true;
    }
    package_xml_name(dir).is_some_and(|n| n == name)
}

/// The `<name>` of `dir/package.xml`, if there is one to read.
fn package_xml_name(dir: &Path) -> Option<String> {
    let file = dir.join("package.xml");
    let meta = std::fs::metadata(&file).ok()?;
    if !meta.is_file() || meta.len() > MAX_PACKAGE_XML {
        return None;
    }
    let text = std::fs::read_to_string(file).ok()?;
    let start = text.find("<name>")? + "<name>".len();
    let end = text[start..].find("</name>")? + start;
    Some(text[start..end].trim().to_string())
}

/// A folder below `root` (at most [`CRAWL_DEPTH`] down) that is package `name`, by its
/// `package.xml`; folders are read in name order, so the answer does not depend on the file
/// system's.
fn crawl(root: &Path, name: &str) -> Option<PathBuf> {
    let mut level = vec![root.to_path_buf()];
    let mut read = 0;
    for _ in 0..CRAWL_DEPTH {
        let mut next = Vec::new();
        for dir in level {
            read += 1;
            if read > CRAWL_FOLDERS {
                return None;
            }
            let Ok(entries) = std::fs::read_dir(&dir) else {
                continue;
            };
            let mut subs: Vec<PathBuf> = entries
                .filter_map(|e| e.ok())
                .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
                .map(|e| e.path())
                .collect();
            subs.sort();
            for sub in subs {
                if package_xml_name(&sub).is_some_and(|n| n == name) {
                    return Some(sub);
                }
                next.push(sub);
            }
        }
        level = next;
    }
    None
}
