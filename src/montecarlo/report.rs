//! A study in a run's JSON report (`montecarlo`), and `armcheck merge`: shards' reports
//! combined into the report one machine gives.
//!
//! The section holds everything the study's summary and checks are made from (the settings,
//! the joints, every sample run, the scenario's declared verdict), so that merging needs the
//! shards' reports alone. The summary is a function of the samples in index order, which are
//! the same on every machine, so the merged summary is the one-machine summary bit for bit.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::check::{self, Check, CheckKind, CheckSelector, Expectation, Verdict};
use crate::montecarlo::settings::{KnobDistribution, MonteCarlo, TrackingQuantile};
use crate::montecarlo::study::{self, Sample, Summary};
use crate::partition::Partition;
use crate::simulate::SimSettings;

/// What a study's section says of its scenario, beside the study.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Context {
    /// The scenario file, as given on the command line.
    pub scenario: String,
    /// FNV-1a of the scenario file's text, in hex: shards of different files do not merge.
    pub source_hash: String,
    /// The joints' names, base first.
    pub joints: Vec<String>,
    /// Per joint, the unit of its positions (`rad` or `m`).
    pub units: Vec<String>,
    /// The scenario's declared verdict.
    pub expect: Expectation,
    /// The failures it declares.
    pub expect_failures: Vec<String>,
    /// `[checks] max_tracking_error` (rad): drawn in the study's figure.
    pub max_tracking_error: f64,
    /// The command that replays a sample, its index after it.
    pub replay: String,
}

/// The `montecarlo` section of a report.
#[derive(Serialize, Deserialize)]
pub struct Section {
    /// Samples of the whole study.
    pub samples: usize,
    /// Its seed.
    pub seed: u64,
    /// The shard of the samples this report holds (`count:K/N`, `hash:K/N`), or `null`.
    pub partition: Option<String>,
    /// The distributions (file units).
    pub knobs: Vec<KnobDistribution>,
    /// The file's angle unit.
    pub angle_unit: String,
    /// Radians per angle unit.
    pub angle_scale: f64,
    /// `max_failure_rate`.
    pub max_failure_rate: Option<f64>,
    /// `tracking_quantile` (SI).
    pub tracking_quantile: Option<TrackingQuantile>,
    /// The scenario.
    #[serde(flatten)]
    pub context: Context,
    /// The summary of every sample (`null` in a shard's report: `armcheck merge` makes it from
    /// the samples, so it is never read back).
    #[serde(skip_deserializing)]
    pub summary: Option<Summary>,
    /// Why no sample ran, if none did.
    pub why_none: Option<String>,
    /// Every sample run, in index order.
    pub results: Vec<Sample>,
    /// Wall time of the samples (s, summed over merged shards): not deterministic.
    pub wall_time_s: f64,
    /// Samples per second of wall time: not deterministic.
    pub samples_per_second: f64,
}

/// The section of `study` of the scenario `context` describes.
pub fn section(study: &crate::montecarlo::Study, context: Context) -> serde_json::Value {
    let mc = &study.settings;
    let s = Section {
        samples: mc.samples,
        seed: mc.seed,
        partition: study.partition.map(|p| p.to_string()),
        knobs: mc.knobs.clone(),
        angle_unit: mc.angle.0.to_string(),
        angle_scale: mc.angle.1,
        max_failure_rate: mc.max_failure_rate,
        tracking_quantile: mc.tracking_quantile,
        context,
        summary: (!study.is_shard()).then(|| study.summary.clone()),
        why_none: study.why_none.clone(),
        results: study.samples.clone(),
        wall_time_s: study.wall_time_s,
        samples_per_second: study.samples.len() as f64 / study.wall_time_s.max(1e-9),
    };
    serde_json::to_value(&s).unwrap_or(serde_json::Value::Null)
}

/// The settings a section was made with (enough for its summary, checks and text: the base
/// `[sim]` is not needed once the samples have run).
fn settings_of(s: &Section) -> MonteCarlo {
    let angle: &'static str = if s.angle_unit == "deg" { "deg" } else { "rad" };
    MonteCarlo {
        samples: s.samples,
        seed: s.seed,
        knobs: s.knobs.clone(),
        max_failure_rate: s.max_failure_rate,
        tracking_quantile: s.tracking_quantile,
        angle: (angle, s.angle_scale),
        base: SimSettings::new(s.context.joints.len()),
        added_friction: Vec::new(),
        partition: None,
    }
}

/// Shards merged: the merged report, its verdict, and what the text shows.
pub struct Merged {
    /// The report one machine would have written (apart from wall times).
    pub report: serde_json::Value,
    /// The verdict with the study's checks.
    pub verdict: Verdict,
    /// The study's settings.
    pub settings: MonteCarlo,
    /// Its summary.
    pub summary: Summary,
    /// Every sample, in index order.
    pub samples: Vec<Sample>,
    /// The scenario.
    pub context: Context,
    /// Shards merged.
    pub shards: usize,
}

/// Merges the reports `files` (path and text) of a study's shards. Errors name the file and
/// what does not fit: not a study's report, a different scenario, seed or sample count, a
/// shard given twice or missing, a sample that is not its shard's.
pub fn merge(files: &[(PathBuf, String)]) -> Result<Merged, String> {
    let name = |p: &Path| p.display().to_string();
    let mut reports = Vec::with_capacity(files.len());
    for (path, text) in files {
        let value: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| format!("{}: not a JSON report: {e}", name(path)))?;
        let raw = value.get("montecarlo").filter(|v| !v.is_null()).ok_or_else(|| {
            format!(
                "{}: no `montecarlo` section: not the report of a scenario with a [montecarlo] study",
                name(path)
            )
        })?;
        let section: Section = serde_json::from_value(raw.clone())
            .map_err(|e| format!("{}: `montecarlo` section: {e}", name(path)))?;
        let partition = match &section.partition {
            None => Partition {
                hash: false,
                shard: 1,
                total: 1,
            },
            Some(p) => p
                .parse::<Partition>()
                .map_err(|e| format!("{}: `montecarlo.partition`: {e}", name(path)))?,
        };
        reports.push((path, value, section, partition));
    }
    let Some((first_path, first_value, first, first_partition)) = reports.first() else {
        return Err("give the reports (JSON) of the shards to merge".into());
    };
    let mut by_shard: BTreeMap<u64, &Path> = BTreeMap::new();
    for (path, _, s, p) in &reports {
        let differs = |what: &str, mine: String, theirs: String| {
            format!(
                "{}: {what} {mine} differs from {}'s {theirs}: shards of one study come from the same scenario file, seed and sample count",
                name(path),
                name(first_path),
            )
        };
        if s.seed != first.seed {
            return Err(differs("seed", s.seed.to_string(), first.seed.to_string()));
        }
        if s.samples != first.samples {
            return Err(differs(
                "samples",
                s.samples.to_string(),
                first.samples.to_string(),
            ));
        }
        if s.context.source_hash != first.context.source_hash {
            return Err(differs(
                "the scenario",
                format!("{} ({})", s.context.scenario, s.context.source_hash),
                format!("{} ({})", first.context.scenario, first.context.source_hash),
            ));
        }
        if (p.hash, p.total) != (first_partition.hash, first_partition.total) {
            return Err(differs(
                "partition",
                p.to_string(),
                first_partition.to_string(),
            ));
        }
        if let Some(other) = by_shard.insert(p.shard, path) {
            return Err(format!(
                "{}: shard {p} is given twice (also {})",
                name(path),
                name(other)
            ));
        }
        if s.samples > crate::bounds::MAX_SAMPLES {
            return Err(format!(
                "{}: `montecarlo.samples` {} is beyond the {} a study may have",
                name(path),
                s.samples,
                crate::bounds::MAX_SAMPLES
            ));
        }
        let n = s.context.joints.len();
        if s.context.units.len() != n {
            return Err(format!(
                "{}: `montecarlo.units` has {} entries for {n} joints",
                name(path),
                s.context.units.len()
            ));
        }
        for sample in &s.results {
            let lengths = [
                sample.max_tracking_error.len(),
                sample.final_error.len(),
                sample.max_abs_torque.len(),
                sample.integration_error.len(),
            ];
            if lengths.iter().any(|&l| l != n) {
                return Err(format!(
                    "{}: sample {}: its per-joint figures do not have one entry for each of the {n} joints",
                    name(path),
                    sample.index
                ));
            }
            if sample.index >= s.samples || !p.has_sample(sample.index) {
                return Err(format!(
                    "{}: sample {} is not one of shard {p}'s",
                    name(path),
                    sample.index
                ));
            }
        }
    }
    // The first few missing (by_shard holds one entry per report, so they are found early).
    let missing: Vec<String> = (1..=first_partition.total)
        .filter(|k| !by_shard.contains_key(k))
        .take(8)
        .map(|k| format!("{k}/{}", first_partition.total))
        .collect();
    if !missing.is_empty() {
        return Err(format!(
            "shard(s) {} missing: give every shard's report",
            missing.join(", ")
        ));
    }
    let mut samples: Vec<Sample> = reports
        .iter()
        .flat_map(|(_, _, s, _)| s.results.iter().cloned())
        .collect();
    samples.sort_by_key(|s| s.index);
    // Each shard ran every one of its samples unless none ran at all (then none did).
    let ran_all =
        samples.len() == first.samples && samples.iter().enumerate().all(|(i, s)| s.index == i);
    if !ran_all && !samples.is_empty() {
        return Err(format!(
            "the shards hold {} distinct samples of the study's {}: a report is incomplete",
            samples.len(),
            first.samples
        ));
    }
    let settings = settings_of(first);
    let context = first.context.clone();
    let summary = study::summarise(&settings, &samples, &context.joints);
    let units: Vec<&'static str> = context
        .units
        .iter()
        .map(|u| if u == "m" { "m" } else { "rad" })
        .collect();
    let why_none = reports.iter().find_map(|(_, _, s, _)| s.why_none.clone());
    let study_checks = study::checks(&settings, &summary, &samples, &units, why_none.as_deref());
    // The nominal run's checks, which every shard made alike.
    let nominal = |v: &serde_json::Value, path: &Path| -> Result<Vec<Check>, String> {
        let checks: Vec<Check> =
            serde_json::from_value(v.get("checks").cloned().unwrap_or_default())
                .map_err(|e| format!("{}: `checks`: {e}", name(path)))?;
        Ok(checks
            .into_iter()
            .filter(|c| !matches!(c.kind, CheckKind::FailureRate | CheckKind::TrackingQuantile))
            .collect())
    };
    let mut checks = nominal(first_value, first_path)?;
    for (path, value, _, _) in &reports[1..] {
        let theirs = nominal(value, path)?;
        let verdicts = |c: &[Check]| {
            c.iter()
                .map(|c| (c.name.clone(), c.passed))
                .collect::<Vec<_>>()
        };
        if verdicts(&theirs) != verdicts(&checks) {
            return Err(format!(
                "{}: its nominal run's checks differ from {}'s: the shards did not run the same scenario",
                name(path),
                name(first_path)
            ));
        }
    }
    checks.extend(study_checks);
    check::name_joints(&mut checks, &context.joints);
    let selectors = context
        .expect_failures
        .iter()
        .map(|s| CheckSelector::parse(s, &context.joints))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| format!("{}: `montecarlo.expect_failures`: {e}", name(first_path)))?;
    let verdict = check::verdict(checks, context.expect, &selectors);
    let wall: f64 = reports.iter().map(|(_, _, s, _)| s.wall_time_s).sum();
    let merged = Section {
        samples: first.samples,
        seed: first.seed,
        partition: None,
        knobs: first.knobs.clone(),
        angle_unit: first.angle_unit.clone(),
        angle_scale: first.angle_scale,
        max_failure_rate: first.max_failure_rate,
        tracking_quantile: first.tracking_quantile,
        context: context.clone(),
        summary: Some(summary.clone()),
        why_none,
        results: samples.clone(),
        wall_time_s: wall,
        samples_per_second: samples.len() as f64 / wall.max(1e-9),
    };
    let mut report = first_value.clone();
    if let Some(obj) = report.as_object_mut() {
        let value = |v: serde_json::Result<serde_json::Value>| v.unwrap_or_default();
        obj.insert("montecarlo".into(), value(serde_json::to_value(&merged)));
        obj.insert(
            "checks".into(),
            value(serde_json::to_value(&verdict.checks)),
        );
        obj.insert("passed".into(), verdict.passed.into());
        obj.insert(
            "unmatched_expectations".into(),
            value(serde_json::to_value(&verdict.unmatched_expectations)),
        );
        obj.insert("as_expected".into(), verdict.as_expected.into());
    }
    Ok(Merged {
        report,
        verdict,
        settings,
        summary,
        samples,
        context,
        shards: reports.len(),
    })
}
