//! Recordings: read back in Rust, verified by the real readers (the Rerun CLI and the `mcap`
//! package from PyPI, installed by `.ci/setup-readers`), written atomically.

mod common;

use armcheck::record::mcap::messages::ControlStep;
use prost::Message;
use std::path::Path;
use std::process::Command;

use common::{python, temp_dir, venv};

/// Recordings are lossless: the recorded tracking error's maximum is the summary's exactly (rad).
const RECORDED_ERROR_TOL: f64 = 0.0;

fn armcheck(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_armcheck"))
        .args(args)
        .output()
        .expect("binary runs")
}

/// `armcheck run` of P3 (the longest run) into `dir`, in the background.
fn start_p3(dir: &Path) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_armcheck"))
        .args([
            "run",
            "scenarios/p3-3r-circle.toml",
            "--out",
            dir.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

fn summary(dir: &Path, stem: &str) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join(format!("{stem}.json"))).unwrap())
        .unwrap()
}

#[test]
fn every_shipped_recording_passes_the_real_readers() {
    let dir = temp_dir("all");
    // The scenario files are the data-driven suite: `armcheck check` over scenarios/ (this one
    // batch also makes the recordings every reader below checks).
    let out = armcheck(&["check", "scenarios", "--out", dir.to_str().unwrap()]);
    let table = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{table}");
    assert!(table.contains("0 not, 0 errors"), "{table}");
    assert!(
        table.lines().filter(|l| l.ends_with("  ok")).count() >= 13,
        "{table}"
    );
    let rerun = venv().join("bin/rerun");
    assert!(
        rerun.exists(),
        "the Rerun CLI is not installed: run `bash .ci/setup-readers` (looked for {})",
        rerun.display()
    );
    let out = python(
        "tests/readers/verify_recordings.py",
        &[dir.to_str().unwrap(), rerun.to_str().unwrap()],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rrds = std::fs::read_dir(&dir)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "rrd")
        })
        .count();
    assert!(
        rrds >= 13 && stdout.contains(&format!("{} passed, 0 failed", 2 * rrds)),
        "{stdout}"
    );
    // Lossless: every run's planned torques rebuilt from its MCAP file alone, by independent
    // dynamics, equal the recorded ones (regression: rounding to 1e-3 N m and 1e-3 rad/s^2 put
    // P3's rebuilt torques 3.8e-2 off).
    for e in std::fs::read_dir(&dir).unwrap() {
        let path = e.unwrap().path();
        if path.extension().is_none_or(|x| x != "mcap") {
            continue;
        }
        let out = python(
            "tests/readers/rebuild_torques.py",
            &[path.to_str().unwrap(), &REBUILT_TORQUE_REL_TOL.to_string()],
        );
        assert!(
            out.status.success(),
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Planned torques rebuilt from an MCAP file by independent dynamics against the recorded ones,
/// relative to each joint's largest torque (measured at most 1.4e-15, on P3).
const REBUILT_TORQUE_REL_TOL: f64 = 1e-12;

#[test]
fn mcap_reads_back_in_rust() {
    let dir = temp_dir("mcap");
    let out = armcheck(&[
        "run",
        "scenarios/p1-2r-three-points.toml",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0));
    let s = summary(&dir, "p1-2r-three-points");
    let steps = s["sim"]["steps"].as_u64().unwrap();
    let bytes = std::fs::read(dir.join("p1-2r-three-points.mcap")).unwrap();
    let summ = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    let stats = summ.stats.as_ref().expect("statistics");
    let topic_id = |topic: &str| {
        summ.channels
            .values()
            .find(|c| c.topic == topic)
            .unwrap()
            .id
    };
    assert_eq!(stats.channel_message_counts[&topic_id("/control")], steps);
    // Every step decodes; the error's maximum over the motion is the summary's.
    let mut worst = [0.0f64; 2];
    let end = (s["total_time"].as_f64().unwrap() * 1e9).round() as u64;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != "/control" {
            continue;
        }
        let step = ControlStep::decode(&*m.data).unwrap();
        assert_eq!(step.joints, ["j1", "j2"]);
        if m.log_time <= end {
            for j in 0..2 {
                worst[j] = worst[j].max(step.tracking_error[j].abs());
            }
        }
    }
    for j in 0..2 {
        let want = s["sim"]["max_tracking_error"][j].as_f64().unwrap();
        assert!(
            (worst[j] - want).abs() <= RECORDED_ERROR_TOL,
            "joint {j}: {} vs {want}",
            worst[j]
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn rrd_reads_back_in_rust() {
    use re_log_types::LogMsg;
    let dir = temp_dir("rrd");
    let out = armcheck(&[
        "run",
        "scenarios/p3-3r-circle.toml",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0));
    let file = std::io::BufReader::new(std::fs::File::open(dir.join("p3-3r-circle.rrd")).unwrap());
    let mut entities = std::collections::BTreeSet::new();
    let mut stores = std::collections::BTreeSet::new();
    let mut views = std::collections::BTreeSet::new();
    let mut ids = std::collections::BTreeSet::new();
    for msg in re_log_encoding::DecoderApp::decode_lazy(file) {
        match msg.unwrap() {
            LogMsg::SetStoreInfo(info) => {
                stores.insert(format!("{:?}", info.info.store_id.kind()));
                ids.insert(info.info.store_id.recording_id().to_string());
            }
            LogMsg::ArrowMsg(store, arrow) => {
                let chunk = re_chunk::Chunk::from_arrow_msg(&arrow).unwrap();
                let path = chunk.entity_path().to_string();
                if format!("{:?}", store.kind()).contains("Blueprint") {
                    if let Some(view) = path.strip_prefix("/view/") {
                        views.insert(view.split('/').next().unwrap_or("").to_string());
                    }
                } else {
                    entities.insert(path);
                }
            }
            LogMsg::BlueprintActivationCommand(_) => {}
        }
    }
    assert!(
        stores.len() == 2,
        "a recording and its blueprint: {stores:?}"
    );
    // A recording named after the scenario, with its properties (name, start time), and an
    // id of its own: the scenario's name and a hash of what the results depend on.
    let recording = ids
        .iter()
        .find(|id| id.starts_with("armcheck-p3-3r-circle-"))
        .unwrap_or_else(|| panic!("recording ids: {ids:?}"));
    assert_eq!(
        recording.len(),
        "armcheck-p3-3r-circle-".len() + 16,
        "{recording}"
    );
    assert!(
        entities.contains("/__properties"),
        "no properties chunk: {entities:?}"
    );
    // The blueprint: the 3D arm, the verdict and six time-series panels.
    assert_eq!(views.len(), 8, "blueprint views: {views:?}");
    for e in [
        "/arm/simulated/links",
        "/arm/planned/joints",
        "/position/j3/simulated",
        "/torque/j1/applied",
        "/tracking_error/j2/error",
        "/tracking_error/upper_bound",
        "/arm/via_points",
        "/verdict",
        "/velocity/j1/upper_limit",
        "/position/j1/virtual_knots",
        "/scenario",
    ] {
        assert!(entities.contains(e), "missing {e}: {entities:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn killing_a_run_mid_write_leaves_no_file_under_the_final_name() {
    // Kill P3's run at several moments; whatever exists under a final name must be complete.
    let mut interrupted = 0;
    for delay_ms in [150u64, 300, 450, 600] {
        let dir = temp_dir(&format!("kill{delay_ms}"));
        let mut child = start_p3(&dir);
        std::thread::sleep(std::time::Duration::from_millis(delay_ms));
        let _ = child.kill();
        let _ = child.wait();
        for name in [
            "p3-3r-circle.mcap",
            "p3-3r-circle.rrd",
            "p3-3r-circle.svg",
            "p3-3r-circle.json",
        ] {
            let path = dir.join(name);
            if !path.exists() {
                continue;
            }
            let bytes = std::fs::read(&path).unwrap();
            match name.rsplit('.').next().unwrap() {
                "mcap" => assert!(
                    mcap::Summary::read(&bytes).unwrap().is_some(),
                    "{name} truncated after {delay_ms} ms"
                ),
                "json" => assert!(
                    serde_json::from_slice::<serde_json::Value>(&bytes).is_ok(),
                    "{name} truncated"
                ),
                "svg" => assert!(
                    String::from_utf8_lossy(&bytes)
                        .trim_end()
                        .ends_with("</svg>"),
                    "{name} truncated"
                ),
                _ => {
                    let file = std::io::BufReader::new(std::fs::File::open(&path).unwrap());
                    assert!(
                        re_log_encoding::DecoderApp::decode_lazy(file).all(|m| m.is_ok()),
                        "{name} truncated"
                    );
                }
            }
        }
        // The summary is written last: without it, the run was cut short.
        interrupted += usize::from(!dir.join("p3-3r-circle.json").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
    assert!(
        interrupted > 0,
        "no run was interrupted: the test did not test anything"
    );
}

#[test]
fn the_streamed_mcap_file_is_the_one_written_at_once() {
    // `armcheck run` streams the MCAP file from the simulation on a thread of its own; the
    // same run written from its finished record must give the same bytes.
    let dir = temp_dir("stream");
    let path = Path::new("scenarios/p1-2r-three-points-point-mass.toml");
    let sc = armcheck::scenario::load(path).unwrap();
    let (run, recorder) = armcheck::run::run_observed(sc, |sc, plan| {
        armcheck::record::Recorder::start(&dir, "streamed", sc, &plan.trajectory)
    })
    .unwrap();
    let json = armcheck::report::run_report(&run).to_string();
    let rec = armcheck::record::Recording::new(&run, path, json).unwrap();
    let files = recorder.unwrap().finish(&rec).unwrap();
    let streamed = std::fs::read(&files.mcap).unwrap();
    let at_once = armcheck::record::mcap::write(&rec, std::io::Cursor::new(Vec::new()))
        .unwrap()
        .into_inner();
    assert!(streamed.len() > 100_000, "{} bytes", streamed.len());
    assert!(streamed == at_once, "the streamed file differs");
    // Nothing but the three recordings is left in the directory (no temporary file).
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["streamed.mcap", "streamed.rrd", "streamed.svg"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_failing_recording_is_an_error_and_leaves_nothing() {
    // The output "directory" is a file: the recorder cannot start, the run still completes,
    // and finishing reports the error instead of panicking.
    let dir = temp_dir("fail");
    let blocker = dir.join("not-a-dir");
    std::fs::write(&blocker, "x").unwrap();
    let path = Path::new("scenarios/p1-2r-three-points.toml");
    let sc = armcheck::scenario::load(path).unwrap();
    let (run, recorder) = armcheck::run::run_observed(sc, |sc, plan| {
        armcheck::record::Recorder::start(&blocker, "p1", sc, &plan.trajectory)
    })
    .unwrap();
    assert!(run.verdict.passed);
    let json = armcheck::report::run_report(&run).to_string();
    let rec = armcheck::record::Recording::new(&run, path, json).unwrap();
    let err = format!("{:#}", recorder.unwrap().finish(&rec).unwrap_err());
    // The first failure is reported, naming the directory and the file.
    let want = format!("cannot create the directory {} for p1.", blocker.display());
    assert!(err.contains(&want), "{err}");
    let names: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
    assert_eq!(names.len(), 1, "only the blocking file: {names:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_interrupted_run_leaves_no_file_at_all() {
    // SIGINT while P3 is simulated (its MCAP file is being streamed): exit 130, and neither a
    // recording under its final name nor a temporary file is left.
    let mut interrupted = 0;
    for delay_ms in [100u64, 200, 300] {
        let dir = temp_dir(&format!("int{delay_ms}"));
        let child = start_p3(&dir);
        std::thread::sleep(std::time::Duration::from_millis(delay_ms));
        let sent = Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status()
            .unwrap();
        assert!(sent.success());
        let out = child.wait_with_output().unwrap();
        let left: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        if out.status.code() == Some(130) {
            interrupted += 1;
            assert!(left.is_empty(), "after {delay_ms} ms: {left:?}");
            assert!(String::from_utf8_lossy(&out.stderr).contains("interrupted"));
        } else if out.status.code().is_none() {
            // Signalled before the handler was installed (a very slow start): nothing begun.
            assert!(left.is_empty(), "after {delay_ms} ms: {left:?}");
        } else {
            // Finished before the signal: then everything is there and complete.
            assert_eq!(out.status.code(), Some(0), "{out:?}");
            assert_eq!(left.len(), 4, "{left:?}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
    assert!(
        interrupted > 0,
        "no run was interrupted: the test did not test anything"
    );
}

/// The summary JSON without its measured wall times (the README names them).
fn without_wall_times(json: &str) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_str(json).unwrap();
    fn strip(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                for key in ["solve_time_s", "wall_time_s", "real_time_factor"] {
                    m.remove(key);
                }
                m.values_mut().for_each(strip);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    strip(&mut v);
    v
}

#[test]
fn mcap_files_are_deterministic_but_for_the_named_wall_times() {
    // Two runs of the same scenario: every message identical (channel, sequence, log time,
    // bytes) and the metadata identical once the summary's wall times are removed. A planar
    // arm, and a 6-joint URDF arm (its three runs on two threads, its scene from the URDF).
    for name in ["p2-2r-ten-points", "ur5e-six-points"] {
        let dirs = [
            temp_dir(&format!("det-a-{name}")),
            temp_dir(&format!("det-b-{name}")),
        ];
        for dir in &dirs {
            run_shipped(name, dir);
        }
        let read = |dir: &Path| {
            let bytes = std::fs::read(dir.join(format!("{name}.mcap"))).unwrap();
            let messages: Vec<_> = mcap::MessageStream::new(&bytes)
                .unwrap()
                .map(|m| {
                    let m = m.unwrap();
                    (m.channel.id, m.sequence, m.log_time, m.data.into_owned())
                })
                .collect();
            let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
            let mut metadata = std::collections::BTreeMap::new();
            for index in &summary.metadata_indexes {
                let mut m = mcap::read::metadata(&bytes, index).unwrap();
                if let Some(json) = m.metadata.remove("json") {
                    m.metadata
                        .insert("json".into(), without_wall_times(&json).to_string());
                }
                metadata.insert(m.name, m.metadata);
            }
            let json = std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap();
            (messages, metadata, without_wall_times(&json))
        };
        let (a, b) = (read(&dirs[0]), read(&dirs[1]));
        assert!(a.0.len() > 3_000, "{name}: {} messages", a.0.len());
        assert!(a.0 == b.0, "{name}: messages differ between two runs");
        assert_eq!(a.1.len(), 2, "{name}");
        assert_eq!(a.1, b.1, "{name}");
        assert_eq!(a.2, b.2, "{name}: the JSON summaries differ");
        for dir in dirs {
            std::fs::remove_dir_all(dir).unwrap();
        }
    }
}

#[test]
fn two_runs_of_changed_inputs_are_two_recordings() {
    // Regression: the recording id was `armcheck-<scenario>` for every run, so a baseline and a
    // changed run opened together merged into one interleaved recording in the viewer.
    let id_of = |text: &str| {
        let sc = armcheck::scenario::parse(text, Path::new("p1-2r-three-points.toml")).unwrap();
        let run = armcheck::run::run(sc).unwrap();
        let rec =
            armcheck::record::Recording::new(&run, Path::new("p1.toml"), String::new()).unwrap();
        armcheck::record::rerun::recording_id(&rec)
    };
    let base = std::fs::read_to_string("scenarios/p1-2r-three-points.toml").unwrap();
    let changed = base.replacen("torque = 40.0", "torque = 39.0", 1);
    assert_ne!(base, changed);
    let (a, b) = (id_of(&base), id_of(&changed));
    assert_ne!(a, b, "two different runs share a recording id");
    assert_eq!(a, id_of(&base), "a rerun of the same inputs keeps its id");
    assert!(a.starts_with("armcheck-p1-2r-three-points-"), "{a}");
}

#[test]
fn the_foxglove_layout_names_only_recorded_topics() {
    // docs/foxglove-layout.json opens the 3D scene and the key plots; every topic it plots or
    // shows must be one the recordings have.
    let layout: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("docs/foxglove-layout.json").unwrap())
            .unwrap();
    let recorded = ["/control", "/limits", "/knots", "/tf", "/scene"];
    let mut named = Vec::new();
    for (id, panel) in layout["configById"].as_object().unwrap() {
        for path in panel["paths"].as_array().into_iter().flatten() {
            let value = path["value"].as_str().unwrap();
            named.push((id.clone(), value.split('.').next().unwrap().to_string()));
        }
        for topic in panel["topics"]
            .as_object()
            .into_iter()
            .flatten()
            .map(|(t, _)| t)
        {
            named.push((id.clone(), topic.clone()));
        }
    }
    assert!(named.len() >= 10, "{named:?}");
    for (id, topic) in &named {
        assert!(recorded.contains(&topic.as_str()), "{id} names {topic}");
    }
}

/// `armcheck run` of `scenario` in `dir`, its recordings written there.
fn run_in(dir: &Path, scenario: &str) -> std::process::Output {
    armcheck(&[
        "run",
        dir.join(scenario).to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ])
}

/// `armcheck run` of the shipped scenario `name` into `dir`, which must pass.
fn run_shipped(name: &str, dir: &Path) {
    let out = armcheck(&[
        "run",
        &format!("scenarios/{name}.toml"),
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The real Rerun reader (`rerun rrd verify`) accepts the file.
fn assert_rrd_verifies(rrd: &Path) {
    let verify = Command::new(venv().join("bin/rerun"))
        .args(["rrd", "verify", rrd.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        verify.status.success(),
        "{}: {}",
        rrd.display(),
        String::from_utf8_lossy(&verify.stderr)
    );
}

#[test]
fn urdf_meshes_reach_both_recordings() {
    // A 3-joint URDF whose first link's visual is an STL mesh beside it (an ASCII triangle),
    // whose second names a package:// mesh that is not there (drawn as a small sphere) and
    // whose third has no visual (a capsule).
    let dir = temp_dir("mesh");
    let stl = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\nvertex 0 0.1 0\nendloop\nendfacet\nendsolid t\n";
    std::fs::write(dir.join("tri.stl"), stl).unwrap();
    let link = |name: &str, mesh: &str| {
        format!(
            "<link name=\"{name}\"><inertial><origin xyz=\"0.2 0 0\"/><mass value=\"2\"/><inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.02\" iyz=\"0\" izz=\"0.02\"/></inertial><visual><geometry><mesh filename=\"{mesh}\"/></geometry></visual></link>"
        )
    };
    let urdf = format!(
        "<robot name=\"m\"><link name=\"base\"/>{}{}<joint name=\"a\" type=\"revolute\"><parent link=\"base\"/><child link=\"l1\"/><axis xyz=\"0 0 1\"/><limit lower=\"-3\" upper=\"3\" effort=\"50\" velocity=\"2\"/></joint><joint name=\"b\" type=\"revolute\"><parent link=\"l1\"/><child link=\"l2\"/><origin xyz=\"0.4 0 0\"/><axis xyz=\"0 1 0\"/><limit lower=\"-3\" upper=\"3\" effort=\"50\" velocity=\"2\"/></joint></robot>",
        link("l1", "tri.stl"),
        link("l2", "package://nowhere/meshes/missing.dae")
    )
    .replace(
        "</robot>",
        "<link name=\"l3\"><inertial><mass value=\"1\"/><inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.01\" iyz=\"0\" izz=\"0.01\"/></inertial></link><joint name=\"c\" type=\"revolute\"><parent link=\"l2\"/><child link=\"l3\"/><origin xyz=\"0.3 0 0\"/><axis xyz=\"0 1 0\"/><limit lower=\"-3\" upper=\"3\" effort=\"50\" velocity=\"2\"/></joint><link name=\"tip\"/><joint name=\"t\" type=\"fixed\"><parent link=\"l3\"/><child link=\"tip\"/><origin xyz=\"0.2 0 0\"/></joint></robot>",
    );
    std::fs::write(dir.join("m.urdf"), urdf).unwrap();
    std::fs::write(
        dir.join("m.toml"),
        "[arm]\nurdf = \"m.urdf\"\n[path]\npoints = [[0.0, 0.0, 0.0], [0.8, 0.5, 0.3]]\n[limits]\nacceleration = 4.0\n",
    )
    .unwrap();
    let out = run_in(&dir, "m.toml");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The MCAP scene: the simulated link 1 carries the STL's bytes as a model primitive, link 2
    // a stand-in sphere.
    let bytes = std::fs::read(dir.join("m.mcap")).unwrap();
    let mut scene = None;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/scene" {
            scene = Some(foxglove::schemas::SceneUpdate::decode(&*m.data).unwrap());
        }
    }
    let scene = scene.expect("a scene message");
    let entity = |id: &str| scene.entities.iter().find(|e| e.id == id).unwrap();
    let l1 = entity("sim/link1");
    assert_eq!(l1.models.len(), 1);
    assert_eq!(l1.models[0].media_type, "model/stl");
    assert_eq!(&l1.models[0].data[..], stl.as_bytes());
    assert!(entity("sim/link2").models.is_empty());
    // Link 3 has no visual: a cylinder from its joint to the tip (0.2 m along x), laid along it.
    let c = &entity("sim/link3").cylinders;
    assert_eq!(c.len(), 1);
    let size = c[0].size.as_ref().unwrap();
    assert!((size.z - 0.2).abs() < 1e-12, "{size:?}");
    let at = c[0].pose.as_ref().unwrap().position.as_ref().unwrap();
    assert!((at.x - 0.1).abs() < 1e-12 && at.y.abs() < 1e-12 && at.z.abs() < 1e-12);
    // The .rrd holds the mesh as an Asset3D (the real Rerun reader verifies the file).
    let rrd = dir.join("m.rrd");
    assert_rrd_verifies(&rrd);
    let text = String::from_utf8_lossy(&std::fs::read(&rrd).unwrap()).into_owned();
    assert!(text.contains("Asset3D"), "no Asset3D in the .rrd");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A COLLADA file of one triangle, (0, 0, 0), (0.1, 0, 0), (0, 0.1, 0) in units of 0.5 m (the
/// fuzzer mutates the same file).
const TRIANGLE_DAE: &str = include_str!("meshes/triangle.dae");

/// Runs a 1-joint URDF arm whose link's visual is `dae` (a COLLADA file beside the URDF):
/// the run's output, and per chunk of the .rrd holding a Mesh3D its entity and its table.
fn run_with_collada(name: &str, dae: &str) -> (std::process::Output, Vec<(String, String)>) {
    use re_log_types::LogMsg;
    let dir = temp_dir(name);
    std::fs::write(dir.join("tri.dae"), dae).unwrap();
    let urdf = "<robot name=\"d\"><link name=\"base\"/><link name=\"l1\"><inertial><origin xyz=\"0.2 0 0\"/><mass value=\"2\"/><inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.02\" iyz=\"0\" izz=\"0.02\"/></inertial><visual><geometry><mesh filename=\"tri.dae\"/></geometry></visual></link><joint name=\"a\" type=\"revolute\"><parent link=\"base\"/><child link=\"l1\"/><axis xyz=\"0 0 1\"/><limit lower=\"-3\" upper=\"3\" effort=\"50\" velocity=\"2\"/></joint></robot>";
    std::fs::write(dir.join("d.urdf"), urdf).unwrap();
    std::fs::write(
        dir.join("d.toml"),
        "[arm]\nurdf = \"d.urdf\"\n[path]\npoints = [[0.0], [0.8]]\n[limits]\nacceleration = 4.0\n",
    )
    .unwrap();
    let out = run_in(&dir, "d.toml");
    let mut meshes = Vec::new();
    if out.status.success() {
        let rrd = dir.join("d.rrd");
        assert_rrd_verifies(&rrd);
        let file = std::io::BufReader::new(std::fs::File::open(&rrd).unwrap());
        for msg in re_log_encoding::DecoderApp::decode_lazy(file) {
            if let LogMsg::ArrowMsg(_, arrow) = msg.unwrap() {
                let chunk = re_chunk::Chunk::from_arrow_msg(&arrow).unwrap();
                let shown = format!("{chunk}");
                if shown.contains("Mesh3D:vertex_positions") {
                    meshes.push((chunk.entity_path().to_string(), shown));
                }
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
    (out, meshes)
}

#[test]
fn collada_meshes_are_triangles_in_rerun() {
    // Rerun's Asset3D does not read COLLADA, which real URDFs use for visuals (UR's own
    // description does): the .rrd gets the file's triangles as a Mesh3D, in metres.
    let (out, meshes) = run_with_collada("dae", TRIANGLE_DAE);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // One for the planned ghost, one for the simulated arm, on body 1.
    assert_eq!(
        meshes.len(),
        2,
        "{:?}",
        meshes.iter().map(|m| &m.0).collect::<Vec<_>>()
    );
    for (path, shown) in &meshes {
        assert!(path.contains("body1"), "{path}");
        // The file's 0.1 in units of 0.5 m: 0.05 m.
        assert!(shown.contains("0.05"), "{path}: {shown}");
        assert!(shown.contains("Mesh3D:triangle_indices"), "{path}");
    }
}

#[test]
fn malformed_collada_meshes_are_stand_ins_not_failures() {
    // mesh-loader 0.1 panics on some of these (found by hand): each must leave the run and its
    // verdict alone, print nothing, and draw the stand-in instead of a mesh.
    let cases = [
        (
            "accessor past its array",
            TRIANGLE_DAE.replace(
                "count=\"3\" stride=\"3\"",
                "count=\"99999999\" stride=\"3\"",
            ),
        ),
        (
            "zero stride",
            TRIANGLE_DAE.replace("stride=\"3\"", "stride=\"0\""),
        ),
        (
            "index past the vertices",
            TRIANGLE_DAE.replace("<p>0 1 2</p>", "<p>0 1 7</p>"),
        ),
        (
            "source naming itself",
            TRIANGLE_DAE.replace("source=\"#tri-pos\"", "source=\"#tri-vtx\""),
        ),
        (
            "NaN vertex",
            TRIANGLE_DAE.replace("0 0 0 0.1", "nan 0 0 0.1"),
        ),
        (
            "truncated",
            TRIANGLE_DAE[..TRIANGLE_DAE.len() / 2].to_string(),
        ),
        ("not XML", "\u{0}\u{ff}<COLLADA".to_string()),
    ];
    for (k, (what, dae)) in cases.iter().enumerate() {
        let (out, meshes) = run_with_collada(&format!("bad-dae-{k}"), dae);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{what}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        // Nothing but the line naming what was written.
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.lines().all(|l| l.starts_with("wrote ")),
            "{what}: {stderr}"
        );
        assert!(meshes.is_empty(), "{what}: a mesh was drawn");
    }
}

/// Legend rows in the SVG are this far apart (px) at least: its font is 11 px high.
const LEGEND_ROW_PX: f64 = 12.0;

#[test]
fn svg_legends_fit_beside_their_panels() {
    // Every legend row (the text column right of the panels) stands clear of every other and
    // inside the picture: a 6-joint arm's torque panel has 24 curves, which named one by one
    // ran into the next panel's legend.
    for name in ["p3-3r-circle", "ur5e-eight-points", "stanford-five-points"] {
        let dir = temp_dir(&format!("legend-{name}"));
        run_shipped(name, &dir);
        let svg = std::fs::read_to_string(dir.join(format!("{name}.svg"))).unwrap();
        let attr = |tag: &str, key: &str| -> f64 {
            let at = tag.find(&format!("{key}=\"")).unwrap() + key.len() + 2;
            tag[at..at + tag[at..].find('"').unwrap()].parse().unwrap()
        };
        let height = attr(&svg[..svg.find('>').unwrap()], "height");
        let legend_x = 1000.0 - 190.0 + 28.0;
        let mut rows: Vec<f64> = svg
            .split("<text ")
            .skip(1)
            .filter(|t| attr(t, "x") == legend_x)
            .map(|t| attr(t, "y"))
            .collect();
        rows.sort_by(f64::total_cmp);
        assert!(rows.len() >= 6 * 3, "{name}: {} legend rows", rows.len());
        for w in rows.windows(2) {
            assert!(
                w[1] - w[0] >= LEGEND_ROW_PX,
                "{name}: legend rows at y = {} and {} overlap",
                w[0],
                w[1]
            );
        }
        assert!(rows.last().unwrap() + LEGEND_ROW_PX <= height, "{name}");
        std::fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn the_rerun_sdks_variables_do_not_change_what_is_written() {
    // `RERUN=off` made the SDK's blueprint stream panic, and `_RERUN_TEST_FORCE_SAVE` sends
    // every stream to one file: with either set, the run writes the same recordings as without
    // them, under their own names.
    let plain = temp_dir("rerun-env-plain");
    run_shipped("p1-2r-three-points", &plain);
    for (var, value) in [
        ("RERUN", "off"),
        ("RERUN", "0"),
        ("_RERUN_TEST_FORCE_SAVE", "x.rrd"),
    ] {
        let dir = temp_dir(&format!("rerun-env-{var}-{value}"));
        let out = Command::new(env!("CARGO_BIN_EXE_armcheck"))
            .args(["run", "scenarios/p1-2r-three-points.toml", "--out"])
            .arg(&dir)
            .env(var, value)
            .output()
            .unwrap();
        assert_eq!(
            out.status.code(),
            Some(0),
            "{var}={value}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(!Path::new("x.rrd").exists() && !dir.join("x.rrd").exists());
        let rrd = dir.join("p1-2r-three-points.rrd");
        assert_rrd_verifies(&rrd);
        let (a, b) = (
            std::fs::metadata(plain.join("p1-2r-three-points.rrd"))
                .unwrap()
                .len(),
            std::fs::metadata(&rrd).unwrap().len(),
        );
        // The same content (chunk ids and the start time differ between runs, not the size by
        // more than their encoding).
        assert!(
            a.abs_diff(b) * 100 < a,
            "{var}={value}: {b} bytes against {a}"
        );
        let json = |d: &Path| {
            without_wall_times(&std::fs::read_to_string(d.join("p1-2r-three-points.json")).unwrap())
        };
        assert_eq!(json(&plain), json(&dir), "{var}={value}");
        assert!(dir.join("p1-2r-three-points.mcap").exists());
    }
}
