//! The layout shows the data flow: scenario -> trajectory source (plan | file) -> verify ->
//! simulate -> record -> check. The modules' `crate::` imports (code, not doc comments or unit
//! tests) form no cycle, and only the top of the pipeline (`run`, `batch`, the binary) reads
//! scenario files; the stages below do not know a scenario exists, except the recordings,
//! which write the scenario's own text and name.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The module a source file belongs to (`plan`, `scenario`, `scenario::load`, ...).
fn module_of(path: &Path) -> Option<String> {
    let rel = path.strip_prefix("src").ok()?.with_extension("");
    let rel = rel.to_string_lossy().replace('\\', "/");
    if rel == "lib" || rel == "main" {
        return None;
    }
    if rel == "scenario/load" {
        return Some("scenario::load".into());
    }
    Some(rel.split('/').next()?.to_string())
}

fn sources(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let p = entry.path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// Module -> the modules it names as `crate::NAME`.
fn imports() -> BTreeMap<String, BTreeSet<String>> {
    let mut files = Vec::new();
    sources(Path::new("src"), &mut files);
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for file in files {
        let Some(module) = module_of(&file) else {
            continue;
        };
        let text = std::fs::read_to_string(&file).unwrap();
        let code = text.split("#[cfg(test)]").next().unwrap_or("");
        for line in code.lines().filter(|l| !l.trim_start().starts_with("//")) {
            let mut rest = line;
            while let Some(at) = rest.find("crate::") {
                rest = &rest[at + "crate::".len()..];
                let name: String = rest
                    .chars()
                    .take_while(|c| c.is_ascii_lowercase() || *c == '_')
                    .collect();
                let target = if name == "scenario" && rest[name.len()..].starts_with("::load") {
                    "scenario::load".to_string()
                } else {
                    name
                };
                if !target.is_empty() && target != module {
                    graph.entry(module.clone()).or_default().insert(target);
                }
            }
        }
    }
    graph
}

fn reachable(graph: &BTreeMap<String, BTreeSet<String>>, from: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut stack = vec![from.to_string()];
    while let Some(m) = stack.pop() {
        for next in graph.get(&m).into_iter().flatten() {
            if seen.insert(next.clone()) {
                stack.push(next.clone());
            }
        }
    }
    seen
}

#[test]
fn module_imports_form_no_cycle() {
    let graph = imports();
    for module in graph.keys() {
        assert!(
            !reachable(&graph, module).contains(module),
            "`{module}` imports itself through {:?}",
            graph[module]
        );
    }
}

#[test]
fn nothing_below_the_loader_knows_scenario_files() {
    let graph = imports();
    for (module, targets) in &graph {
        let top = ["run", "batch", "scenario"].contains(&module.as_str());
        if !top {
            assert!(
                !targets.contains("scenario::load"),
                "`{module}` reads scenario files"
            );
        }
        // The stages of the pipeline take what they need through their own types and
        // traits (`plan::Planning`, `simulate::Simulating`, `Problem`).
        if [
            "plan",
            "problem",
            "verify",
            "trajectory",
            "simulate",
            "check",
            "model",
        ]
        .contains(&module.as_str())
        {
            assert!(
                !targets.contains("scenario"),
                "`{module}` imports the scenario: {targets:?}"
            );
        }
    }
}
