//! `check --partition hash:K/N | count:K/N`: shards are disjoint, together run every scenario,
//! and (by hash) keep their members when unrelated scenarios are added; bad partitions are
//! exit-2 errors.

mod common;

use std::collections::BTreeSet;
use std::path::Path;

use armcheck::batch::{Job, Partition, partition_key, stable_hash};
use common::{armcheck, temp_dir};

/// The scenarios a `check` run reported, by its table's first column.
fn ran(stdout: &str) -> BTreeSet<String> {
    stdout
        .lines()
        .skip(1)
        .take_while(|l| !l.contains(" scenarios in "))
        .filter(|l| !l.starts_with(' '))
        .filter_map(|l| l.split_whitespace().next().map(String::from))
        .collect()
}

fn check(root: &Path, partition: &str) -> (i32, BTreeSet<String>, String) {
    let (code, stdout, stderr) =
        armcheck(&["check", root.to_str().unwrap(), "--partition", partition]);
    (code, ran(&stdout), stderr)
}

/// A folder of small scenarios (P1 with its first point moved), `names` of them.
fn folder(tag: &str, names: &[&str]) -> std::path::PathBuf {
    let dir = temp_dir(tag);
    let p1 = std::fs::read_to_string("scenarios/p1-2r-three-points.toml").unwrap();
    for (k, name) in names.iter().enumerate() {
        let text = p1.replace("[-0.1, 2.8]", &format!("[{}, 2.8]", -0.1 - 0.01 * k as f64));
        let path = dir.join(format!("{name}.toml"));
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    }
    dir
}

#[test]
fn shards_are_disjoint_and_cover_every_scenario() {
    let names = ["a", "b", "c", "d", "e", "f", "g", "sub/h", "sub/i"];
    let dir = folder("partition", &names);
    let (code, all, _) = check(&dir, "count:1/1");
    assert_eq!(code, 0);
    assert_eq!(all.len(), names.len());
    for kind in ["hash", "count"] {
        let mut union = BTreeSet::new();
        let mut sizes = Vec::new();
        for k in 1..=3 {
            let (code, shard, stderr) = check(&dir, &format!("{kind}:{k}/3"));
            assert_eq!(code, 0, "{stderr}");
            assert!(
                stderr.contains(&format!("shard {k}/3 by {kind}: {} of 9", shard.len())),
                "{stderr}"
            );
            assert!(union.is_disjoint(&shard), "{kind} {k}");
            union.extend(shard.iter().cloned());
            sizes.push(shard.len());
        }
        assert_eq!(union, all, "{kind}");
        if kind == "count" {
            assert_eq!(sizes, [3, 3, 3]);
        }
    }
}

#[test]
fn a_scenarios_hash_shard_does_not_change_when_others_are_added() {
    let before = folder("partition-before", &["a", "b", "c", "d", "e", "f"]);
    let after = folder(
        "partition-after",
        &["a", "b", "c", "d", "e", "f", "new1", "new2", "zz"],
    );
    for k in 1..=2 {
        let (_, old, _) = check(&before, &format!("hash:{k}/2"));
        let (_, new, _) = check(&after, &format!("hash:{k}/2"));
        let strip = |s: &BTreeSet<String>, root: &Path| -> BTreeSet<String> {
            s.iter()
                .map(|p| p.strip_prefix(root.to_str().unwrap()).unwrap().to_string())
                .collect()
        };
        let (old, new) = (strip(&old, &before), strip(&new, &after));
        let kept: BTreeSet<String> = new
            .iter()
            .filter(|p| !p.contains("new") && !p.contains("zz"))
            .cloned()
            .collect();
        assert_eq!(old, kept, "shard {k}");
    }
}

#[test]
fn the_key_is_the_path_below_its_root_and_the_hash_is_fnv1a() {
    // FNV-1a 64 of "" and "a" (its published test vectors).
    assert_eq!(stable_hash(""), 0xcbf29ce484222325);
    assert_eq!(stable_hash("a"), 0xaf63dc4c8601ec8c);
    let job = Job::scenario(Path::new("/ci/scenarios/sub/x.toml"));
    assert_eq!(
        partition_key(&job, &[Path::new("/ci/scenarios").to_path_buf()]),
        "sub/x.toml"
    );
    assert_eq!(
        partition_key(&job, std::slice::from_ref(&job.scenario)),
        "x.toml"
    );
    let p: Partition = "hash:2/5".parse().unwrap();
    assert_eq!((p.hash, p.shard, p.total), (true, 2, 5));
}

#[test]
fn bad_partitions_are_usage_errors() {
    for bad in [
        "3/2",
        "hash:3/2",
        "hash:0/4",
        "count:1/0",
        "mod:1/2",
        "hash:a/2",
        "hash:1",
    ] {
        let (code, _, stderr) = armcheck(&["check", "scenarios", "--partition", bad]);
        assert_eq!(code, 2, "{bad}: {stderr}");
        assert!(
            stderr.contains("--partition") && stderr.contains(bad),
            "{bad}: {stderr}"
        );
    }
}
