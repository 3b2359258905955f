//! Every command and scenario the README and `docs/` mark as runnable, run as a user would:
//! a fenced block whose info string has the word `runnable` (```` ```toml runnable ````,
//! ```` ```sh runnable ````). A TOML block is a scenario file that must load, written beside
//! the shipped ones (so `arms/...` and `trajectories/...` resolve as they do there); a shell
//! block is one command per line, run from a fresh directory that holds the shipped
//! `scenarios/` (linked), and must exit as its trailing `# exit N` says (0 when it says
//! nothing).

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

/// A fenced block: the file it is in, the line its fence opens on, its language, its text.
struct Block {
    file: PathBuf,
    line: usize,
    lang: String,
    text: String,
}

/// The runnable blocks of `file`.
fn runnable_blocks(file: &Path) -> Vec<Block> {
    let text = std::fs::read_to_string(file).unwrap();
    let mut blocks = Vec::new();
    let mut open: Option<(usize, String, bool)> = None;
    let mut body = String::new();
    for (i, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        if let Some(info) = trimmed.strip_prefix("```") {
            match open.take() {
                None => {
                    let mut words = info.split_whitespace();
                    let lang = words.next().unwrap_or("").to_string();
                    let runnable = words.any(|w| w == "runnable");
                    open = Some((i + 1, lang, runnable));
                    body.clear();
                }
                Some((start, lang, runnable)) => {
                    if runnable {
                        blocks.push(Block {
                            file: file.to_path_buf(),
                            line: start,
                            lang,
                            text: std::mem::take(&mut body),
                        });
                    }
                }
            }
        } else if open.is_some() {
            body.push_str(line);
            body.push('\n');
        }
    }
    assert!(open.is_none(), "{}: a fence is not closed", file.display());
    blocks
}

fn documents() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = vec![root.join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
}

/// A fresh directory holding `scenarios/` as shipped (its files linked, not copied), where
/// the commands run and their outputs land.
fn workspace() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = common::temp_dir("docs");
    std::os::unix::fs::symlink(root.join("scenarios"), dir.join("scenarios")).unwrap();
    dir
}

/// The exit code a command line says it has (`# exit N`), and the command without it.
fn expected_exit(line: &str) -> (String, i32) {
    match line.rsplit_once("# exit ") {
        Some((command, code)) => (
            command.trim().to_string(),
            code.trim().parse().expect("`# exit N` takes a number"),
        ),
        None => (line.split(" #").next().unwrap().trim().to_string(), 0),
    }
}

#[test]
fn every_runnable_snippet_runs_as_shown() {
    let blocks: Vec<Block> = documents()
        .iter()
        .flat_map(|f| runnable_blocks(f))
        .collect();
    let (toml, sh): (Vec<&Block>, Vec<&Block>) = blocks.iter().partition(|b| b.lang == "toml");
    assert!(
        toml.len() >= 3 && sh.len() >= 3,
        "{} TOML and {} shell blocks are marked runnable: the marking was lost",
        toml.len(),
        sh.len()
    );
    // Scenarios load beside the shipped arms and trajectories, as the shipped ones do.
    let dir = workspace();
    let beside = dir.join("snippets");
    std::fs::create_dir(&beside).unwrap();
    for sub in ["arms", "trajectories"] {
        std::os::unix::fs::symlink(dir.join("scenarios").join(sub), beside.join(sub)).unwrap();
    }
    for (k, b) in toml.iter().enumerate() {
        let path = beside.join(format!("snippet-{k}.toml"));
        std::fs::write(&path, &b.text).unwrap();
        if let Err(e) = armcheck::scenario::load(&path) {
            panic!(
                "{}:{}: the scenario does not load: {e}\n{}",
                b.file.display(),
                b.line,
                b.text
            );
        }
    }
    // Commands run from the fresh directory with `armcheck` on the PATH.
    let bin = Path::new(env!("CARGO_BIN_EXE_armcheck")).parent().unwrap();
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    for b in &sh {
        for line in b.text.lines().map(str::trim) {
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let (command, expected) = expected_exit(line);
            let out = Command::new("sh")
                .arg("-c")
                .arg(&command)
                .current_dir(&dir)
                .env("PATH", &path)
                .env("RERUN_ANALYTICS", "false")
                .output()
                .unwrap();
            let code = out.status.code().unwrap_or(-1);
            eprintln!("{}:{}: `{command}`: exit {code}", b.file.display(), b.line);
            assert_eq!(
                code,
                expected,
                "{}:{}: `{command}` exited {code}, the document says {expected}\n{}{}",
                b.file.display(),
                b.line,
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
        }
    }
}

/// A scenario with nothing optional in it, to which a test adds one table.
const BASE: &str = r#"name = "keys"
[arm]
links = [
  { length = 0.3, mass = 1.0, com = 0.15, inertia = 0.01 },
  { length = 0.3, mass = 1.0, com = 0.15, inertia = 0.01 },
]
[path]
points = [[0.0, 0.0], [0.5, 0.5]]
"#;

/// One row of a keys table: `| `key` | unit | default | accepted |`.
struct KeyRow {
    table: String,
    key: String,
    default: Option<f64>,
    /// Whole numbers only.
    whole: bool,
    /// Whether the low end itself is excluded ("above").
    open_low: bool,
    range: [f64; 2],
}

/// The rows of every `### [table]` keys table of `docs/scenario-format.md`.
fn key_rows() -> Vec<KeyRow> {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/scenario-format.md"),
    )
    .unwrap();
    let section = text
        .split("## Keys, defaults and ranges")
        .nth(1)
        .expect("the keys section")
        .split("\n## ")
        .next()
        .unwrap();
    let mut rows = Vec::new();
    let mut table = String::new();
    for line in section.lines() {
        if let Some(t) = line.strip_prefix("### [") {
            table = t.trim_end_matches(']').to_string();
            continue;
        }
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() != 6 || !cells[1].starts_with('`') {
            continue;
        }
        let key = cells[1].trim_matches('`').to_string();
        let default = cells[3].parse().ok();
        let mut accepted = cells[4];
        let whole = accepted.starts_with("whole number, ");
        accepted = accepted.trim_start_matches("whole number, ");
        let open_low = accepted.starts_with("above ");
        accepted = accepted.trim_start_matches("above ");
        let accepted = accepted.split(" (").next().unwrap();
        let (lo, hi) = accepted
            .split_once(" to ")
            .unwrap_or_else(|| panic!("[{table}] {key}: `{accepted}` is not `A to B`"));
        rows.push(KeyRow {
            table: table.clone(),
            key,
            default,
            whole,
            open_low,
            range: [lo.parse().unwrap(), hi.parse().unwrap()],
        });
    }
    rows
}

/// The base scenario with `[table] key = value` (and what `[montecarlo]` needs), loaded.
fn with_key(dir: &Path, table: &str, line: &str) -> Result<serde_json::Value, String> {
    // What a key's range needs of another key.
    let extra = match table {
        "montecarlo" if !line.starts_with("samples") => "\nsamples = 1",
        "sim" if line.starts_with("control_rate") => "\nnatural_frequency = 1",
        _ => "",
    };
    let path = dir.join("keys.toml");
    std::fs::write(&path, format!("{BASE}[{table}]\n{line}{extra}\n")).unwrap();
    armcheck::scenario::load(&path)
        .map(|sc| serde_json::to_value(&sc).unwrap())
        .map_err(|e| format!("{}: {}", e.field, e.message))
}

#[test]
fn the_reference_tables_are_the_loaders_defaults_and_ranges() {
    let rows = key_rows();
    assert!(
        rows.len() >= 25,
        "{} rows: the tables were lost",
        rows.len()
    );
    let dir = common::temp_dir("docs-keys");
    let number = |v: f64, whole: bool| {
        if whole {
            format!("{}", v as i64)
        } else {
            format!("{v:e}")
        }
    };
    for r in &rows {
        let (table, key) = (r.table.as_str(), r.key.as_str());
        // The default is what loading without the key gives (the first joint's, per joint).
        if let Some(default) = r.default {
            let loaded = if table == "montecarlo" {
                with_key(&dir, table, "samples = 1")
            } else {
                std::fs::write(dir.join("keys.toml"), BASE).unwrap();
                armcheck::scenario::load(&dir.join("keys.toml"))
                    .map(|sc| serde_json::to_value(&sc).unwrap())
                    .map_err(|e| e.message)
            }
            .unwrap();
            let value = &loaded[table][key];
            let value = value.get(0).unwrap_or(value);
            assert_eq!(
                value.as_f64(),
                Some(default),
                "[{table}] {key}: the document says {default}, the loader gives {value}"
            );
        }
        // Both ends load (the low end unless it is open); just beyond them does not, and the
        // error names the key.
        let [lo, hi] = r.range;
        let step = |v: f64| {
            if r.whole {
                1.0
            } else {
                v.abs().max(1e-300) * 1e-6
            }
        };
        let mut inside = vec![hi];
        let mut outside = vec![hi + step(hi)];
        if r.open_low {
            outside.push(lo);
            inside.push(lo + step(hi) * 1e-6);
        } else {
            inside.push(lo);
            // Below 0: a negative whole number is a type error, which names the key too.
            outside.push(if lo == 0.0 && !r.whole {
                -1e-9
            } else {
                lo - step(lo)
            });
        }
        for v in inside {
            let line = format!("{key} = {}", number(v, r.whole));
            if let Err(e) = with_key(&dir, table, &line) {
                panic!("[{table}] {line}: the document accepts it, the loader says {e}");
            }
        }
        for v in outside {
            let line = format!("{key} = {}", number(v, r.whole));
            match with_key(&dir, table, &line) {
                Ok(_) => panic!("[{table}] {line}: the document refuses it, the loader takes it"),
                Err(e) => assert!(
                    e.starts_with(&format!("{table}.{key}")),
                    "[{table}] {line}: the error does not name the key: {e}"
                ),
            }
        }
    }
}
