//! The hostile-input corpus (`tests/hostile/files/`, made by `tests/hostile/make_corpus.py`):
//! one defect per file, listed in `tests/hostile/manifest.tsv` with the exit code it must
//! give and the field its error must name. Every file goes through `armcheck run`: the exit
//! code is the manifest's, an error (exit 2) starts `FILE:LINE:COLUMN:` and names the field,
//! and nothing panics, aborts or hangs.

use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Wall time one file may take before it counts as a hang (s): the slowest takes 0.2 s.
const HANG_LIMIT: Duration = Duration::from_secs(60);

/// Files in the corpus at least (the issue asks for 150).
const MIN_FILES: usize = 150;

struct Case {
    file: String,
    defect: String,
    exit: i32,
    field: String,
}

fn manifest() -> Vec<Case> {
    let text = std::fs::read_to_string("tests/hostile/manifest.tsv").unwrap();
    text.lines()
        .skip(1)
        .map(|line| {
            let cols: Vec<&str> = line.split('\t').collect();
            assert_eq!(cols.len(), 4, "{line}");
            Case {
                file: cols[0].into(),
                defect: cols[1].into(),
                exit: cols[2].parse().unwrap(),
                field: cols[3].into(),
            }
        })
        .collect()
}

/// Runs one file; returns a problem, if any.
fn check(case: &Case, out: &Path) -> Option<String> {
    let path = format!("tests/hostile/files/{}", case.file);
    let mut child = Command::new(env!("CARGO_BIN_EXE_armcheck"))
        .args(["run", &path, "--out", out.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let clock = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if clock.elapsed() > HANG_LIMIT {
            let _ = child.kill();
            return Some(format!(
                "{} ({}): no answer in {HANG_LIMIT:?}",
                case.file, case.defect
            ));
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    let what = format!("{} ({})", case.file, case.defect);
    let Some(code) = status.code() else {
        return Some(format!("{what}: killed by a signal (abort?): {stderr}"));
    };
    if stderr.contains("panicked") || code == 101 {
        return Some(format!("{what}: panicked: {stderr}"));
    }
    if code != case.exit {
        return Some(format!("{what}: exit {code}, want {}: {stderr}", case.exit));
    }
    if code == 2 {
        let prefix = format!("error: {path}:");
        let located = stderr.starts_with(&prefix)
            && stderr[prefix.len()..]
                .split(':')
                .take(2)
                .all(|n| n.parse::<usize>().is_ok_and(|n| n >= 1));
        if !located {
            return Some(format!("{what}: no FILE:LINE:COLUMN: {stderr}"));
        }
        if !case.field.is_empty() && !stderr.contains(&format!("field `{}`", case.field)) {
            return Some(format!("{what}: does not name `{}`: {stderr}", case.field));
        }
        if stderr.contains("struct ") || stderr.contains("Raw") {
            return Some(format!("{what}: Rust type names in the message: {stderr}"));
        }
    }
    None
}

#[test]
fn every_hostile_file_gets_its_exit_code_and_a_located_message() {
    let cases = manifest();
    assert!(cases.len() >= MIN_FILES, "{} files", cases.len());
    let out = std::env::temp_dir().join(format!("armcheck-hostile-{}", std::process::id()));
    let next = Mutex::new(0usize);
    let problems = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..2 {
            scope.spawn(|| {
                loop {
                    let i = {
                        let mut n = next.lock().unwrap();
                        *n += 1;
                        *n - 1
                    };
                    let Some(case) = cases.get(i) else { break };
                    if let Some(p) = check(case, &out) {
                        problems.lock().unwrap().push(p);
                    }
                }
            });
        }
    });
    let _ = std::fs::remove_dir_all(&out);
    let problems = problems.into_inner().unwrap();
    assert!(
        problems.is_empty(),
        "{} of {} files:\n{}",
        problems.len(),
        cases.len(),
        problems.join("\n")
    );
}
