//! A study's samples, run in parallel, and what they add up to: per-joint quantiles, the failure
//! rate with its exact confidence bound, the worst sample, the knob values that fail, and the
//! study's checks.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use serde::{Deserialize, Serialize};

use crate::check::{self, Check, CheckKind, CheckSettings};
use crate::format;
use crate::montecarlo::settings::{Distribution, Knob, MonteCarlo, Parameters};
use crate::montecarlo::stats;
use crate::plan::Plan;
use crate::simulate::{self, SimSettings, Simulating};

/// One sample's run: what it drew and what its closed loop did (SI; NaN, `null` in JSON, where
/// a figure could not be computed).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Its index, from 0.
    pub index: usize,
    /// What it drew.
    pub parameters: Parameters,
    /// Per joint, max |tracking error| while the plan runs (rad, or m).
    #[serde(deserialize_with = "nan_for_null")]
    pub max_tracking_error: Vec<f64>,
    /// Per joint, |error| at the end of the settle time.
    #[serde(deserialize_with = "nan_for_null")]
    pub final_error: Vec<f64>,
    /// Per joint, max |applied torque| (N m, or N).
    #[serde(deserialize_with = "nan_for_null")]
    pub max_abs_torque: Vec<f64>,
    /// Per joint, the integration error of its tracking figures.
    #[serde(deserialize_with = "nan_for_null")]
    pub integration_error: Vec<f64>,
    /// Control steps with saturation.
    pub saturated_steps: usize,
    /// When the plant's state stopped being finite, if it did.
    pub diverged_at: Option<f64>,
    /// The checks of its run that failed (their names), or why it could not run.
    pub failed: Vec<String>,
}

impl Sample {
    /// Whether any of its checks failed.
    pub fn failed(&self) -> bool {
        !self.failed.is_empty()
    }

    /// Its largest max tracking error over the joints (NaN if any is).
    pub fn worst_error(&self) -> f64 {
        self.max_tracking_error
            .iter()
            .copied()
            .fold(0.0, crate::limits::nan_max)
    }
}

/// `null` read back as NaN (serde_json writes NaN as `null`).
fn nan_for_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    let v: Vec<Option<f64>> = Vec::deserialize(d)?;
    Ok(v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
}

impl<'de> Deserialize<'de> for Parameters {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Value {
            One(f64),
            Each(Vec<f64>),
        }
        let map: BTreeMap<String, serde_json::Value> = BTreeMap::deserialize(d)?;
        let mut values = Vec::new();
        let mut seed = None;
        for (key, v) in map {
            if key == "seed" {
                seed =
                    Some(v.as_u64().ok_or_else(|| {
                        serde::de::Error::custom("`seed`: expected a whole number")
                    })?);
                continue;
            }
            let knob = Knob::ALL
                .into_iter()
                .find(|k| k.name() == key)
                .ok_or_else(|| serde::de::Error::custom(format!("`{key}` is no knob")))?;
            let v: Value = serde_json::from_value(v).map_err(serde::de::Error::custom)?;
            values.push((
                knob,
                match v {
                    Value::One(x) => vec![x],
                    Value::Each(x) => x,
                },
            ));
        }
        values.sort_by_key(|(k, _)| *k);
        Ok(Parameters {
            values,
            seed: seed.ok_or_else(|| serde::de::Error::missing_field("seed"))?,
        })
    }
}

/// A scenario run with one sample's `[sim]` settings.
struct Sampled<'a, S> {
    of: &'a S,
    sim: SimSettings,
}

impl<S: Simulating> Simulating for Sampled<'_, S> {
    fn model(&self) -> &crate::model::Arm {
        self.of.model()
    }

    fn sim_settings(&self) -> &SimSettings {
        &self.sim
    }

    fn torque_limits(&self) -> Option<&[f64]> {
        self.of.torque_limits()
    }
}

/// Runs sample `index`: its closed loop along `plan` (one thread, nothing recorded), checked
/// as the scenario's own run is (`cfg`).
pub fn run_sample(
    mc: &MonteCarlo,
    scenario: &impl Simulating,
    plan: &Plan,
    cfg: &CheckSettings,
    index: usize,
) -> Sample {
    let (parameters, sim) = mc.draw(index);
    let n = scenario.model().num_joints();
    let sampled = Sampled { of: scenario, sim };
    match simulate::simulate_on(&sampled, &plan.trajectory, 1) {
        Ok(report) => {
            let s = &report.summary;
            let failed = check::simulation_checks(cfg, plan, &report)
                .into_iter()
                .filter(|c| !c.passed)
                .map(|c| c.name)
                .collect();
            Sample {
                index,
                parameters,
                max_tracking_error: s.max_tracking_error.clone(),
                final_error: s.final_error.clone(),
                max_abs_torque: s.max_abs_torque.clone(),
                integration_error: s.integration_error.clone(),
                saturated_steps: s.saturated_steps,
                diverged_at: s.diverged_at,
                failed,
            }
        }
        Err(why) => Sample {
            index,
            parameters,
            max_tracking_error: vec![f64::NAN; n],
            final_error: vec![f64::NAN; n],
            max_abs_torque: vec![f64::NAN; n],
            integration_error: vec![f64::NAN; n],
            saturated_steps: 0,
            diverged_at: None,
            failed: vec![format!("simulation: {why}")],
        },
    }
}

/// Runs the samples `indices` on `threads` threads (each sample on one), returned in index
/// order: the same samples whatever the number of threads.
pub fn run_samples(
    mc: &MonteCarlo,
    scenario: &(impl Simulating + Sync),
    plan: &Plan,
    cfg: &CheckSettings,
    indices: &[usize],
    threads: usize,
) -> Vec<Sample> {
    let next = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<Sample>>> = Mutex::new(vec![None; indices.len()]);
    std::thread::scope(|scope| {
        for _ in 0..threads.clamp(1, indices.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&index) = indices.get(i) else { break };
                    let sample = run_sample(mc, scenario, plan, cfg, index);
                    slots.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(sample);
                }
            });
        }
    });
    let mut samples: Vec<Sample> = slots
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .flatten()
        .collect();
    samples.sort_by_key(|s| s.index);
    samples
}

/// Median, 95th and 99th percentile (nearest rank) and maximum of a figure over the samples.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Quantiles {
    /// Median (the nearest-rank 0.5 quantile).
    pub median: f64,
    /// 0.95 quantile.
    pub p95: f64,
    /// 0.99 quantile.
    pub p99: f64,
    /// Largest (NaN if any sample's is).
    pub max: f64,
}

impl Quantiles {
    fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let v = stats::sorted(values);
        Self {
            median: stats::quantile(&v, 0.5),
            p95: stats::quantile(&v, 0.95),
            p99: stats::quantile(&v, 0.99),
            max: stats::quantile(&v, 1.0),
        }
    }
}

/// One joint over the samples.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JointSpread {
    /// The joint's name.
    pub joint: String,
    /// Its max |tracking error| (rad, or m).
    pub max_tracking_error: Quantiles,
    /// Its final error.
    pub final_error: Quantiles,
    /// Its peak applied torque (N m, or N).
    pub peak_torque: Quantiles,
    /// The largest integration error of its tracking figures over the samples: their
    /// numerical uncertainty.
    pub integration_error: f64,
}

/// Where a knob's values fell among failing and passing samples.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct KnobSpread {
    /// The knob.
    pub knob: Knob,
    /// The joint (1-based) of a per-joint knob.
    pub joint: Option<usize>,
    /// [min, max] of its value over the failing samples (file units), if any failed.
    pub failing: Option<[f64; 2]>,
    /// The same over the passing samples.
    pub passing: Option<[f64; 2]>,
}

/// The sample with the largest max tracking error (NaN, a diverged run, counts as largest;
/// the lowest index among equals).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Worst {
    /// Its index.
    pub index: usize,
    /// What it drew.
    pub parameters: Parameters,
    /// Its largest max tracking error over the joints.
    pub max_tracking_error: f64,
    /// The joint (name) where that is.
    pub joint: String,
    /// Its failed checks.
    pub failed: Vec<String>,
}

/// What a study's samples add up to.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Samples run.
    pub samples: usize,
    /// Samples with a failed check.
    pub failures: usize,
    /// failures / samples.
    pub failure_rate: f64,
    /// Its upper confidence bound ([`stats::BOUND_NAME`]).
    pub failure_rate_upper: f64,
    /// What that bound is.
    pub bound: &'static str,
    /// Samples whose actuators saturated.
    pub saturated: usize,
    /// saturated / samples.
    pub saturated_fraction: f64,
    /// Samples whose plant diverged.
    pub diverged: usize,
    /// Per joint.
    pub joints: Vec<JointSpread>,
    /// The worst sample.
    pub worst: Option<Worst>,
    /// Per varied knob (and joint), its values among failing and passing samples.
    pub knobs: Vec<KnobSpread>,
    /// Per failed check's name, in how many samples.
    pub failed_checks: BTreeMap<String, usize>,
}

/// The summary of `samples` (in index order) of study `mc` on an arm with joints `names`.
pub fn summarise(mc: &MonteCarlo, samples: &[Sample], names: &[String]) -> Summary {
    let count = samples.len();
    let failures = samples.iter().filter(|s| s.failed()).count();
    let saturated = samples.iter().filter(|s| s.saturated_steps > 0).count();
    let fraction = |k: usize| {
        if count == 0 {
            f64::NAN
        } else {
            k as f64 / count as f64
        }
    };
    let joints = names
        .iter()
        .enumerate()
        .map(|(j, name)| JointSpread {
            joint: name.clone(),
            max_tracking_error: Quantiles::of(samples.iter().map(|s| s.max_tracking_error[j])),
            final_error: Quantiles::of(samples.iter().map(|s| s.final_error[j])),
            peak_torque: Quantiles::of(samples.iter().map(|s| s.max_abs_torque[j])),
            integration_error: samples
                .iter()
                .map(|s| s.integration_error[j])
                .fold(0.0, crate::limits::nan_max),
        })
        .collect();
    let worst = samples
        .iter()
        .reduce(|best, s| {
            if stats::rank(&s.worst_error(), &best.worst_error()).is_gt() {
                s
            } else {
                best
            }
        })
        .map(|s| {
            let j = (0..names.len())
                .max_by(|&a, &b| {
                    stats::rank(&s.max_tracking_error[a], &s.max_tracking_error[b]).then(b.cmp(&a))
                })
                .unwrap_or(0);
            Worst {
                index: s.index,
                parameters: s.parameters.clone(),
                max_tracking_error: s.worst_error(),
                joint: names.get(j).cloned().unwrap_or_default(),
                failed: s.failed.clone(),
            }
        });
    let mut knobs = Vec::new();
    for k in &mc.knobs {
        for (j, d) in k.each.iter().enumerate() {
            if matches!(d, Distribution::Fixed(_)) {
                continue;
            }
            let span = |failing: bool| {
                samples
                    .iter()
                    .filter(|s| s.failed() == failing)
                    .filter_map(|s| {
                        s.parameters
                            .values
                            .iter()
                            .find(|(kk, _)| *kk == k.knob)
                            .and_then(|(_, v)| v.get(j).copied())
                    })
                    .fold(None, |r: Option<[f64; 2]>, v| {
                        Some(r.map_or([v, v], |[lo, hi]| [lo.min(v), hi.max(v)]))
                    })
            };
            knobs.push(KnobSpread {
                knob: k.knob,
                joint: k.knob.per_joint().then_some(j + 1),
                failing: span(true),
                passing: span(false),
            });
        }
    }
    let mut failed_checks = BTreeMap::new();
    for name in samples.iter().flat_map(|s| &s.failed) {
        *failed_checks.entry(name.clone()).or_insert(0) += 1;
    }
    Summary {
        samples: count,
        failures,
        failure_rate: fraction(failures),
        failure_rate_upper: stats::failure_rate_upper(failures, count),
        bound: stats::BOUND_NAME,
        saturated,
        saturated_fraction: fraction(saturated),
        diverged: samples.iter().filter(|s| s.diverged_at.is_some()).count(),
        joints,
        worst,
        knobs,
        failed_checks,
    }
}

/// The study's checks: `max_failure_rate` (the bound below it) and `tracking_quantile` (per
/// joint); `units` per joint (`rad` or `m`), `why_none` the reason when no sample ran.
pub fn checks(
    mc: &MonteCarlo,
    summary: &Summary,
    samples: &[Sample],
    units: &[&'static str],
    why_none: Option<&str>,
) -> Vec<Check> {
    let mut checks = Vec::new();
    let none = |c: &mut Check| {
        c.message = format!(
            "no Monte Carlo sample ran{}",
            why_none.map_or(String::new(), |w| format!(": {w}"))
        );
    };
    if let Some(max) = mc.max_failure_rate {
        let mut c = Check::new(CheckKind::FailureRate, None, "");
        c.limit = Some(max);
        if summary.samples == 0 {
            none(&mut c);
        } else {
            let upper = summary.failure_rate_upper;
            c.value = Some(upper);
            c.passed = upper < max;
            c.message = format!(
                "{} of {} samples failed ({} %); the {} of the failure rate is {} %, {} max_failure_rate {} %",
                summary.failures,
                summary.samples,
                format::num(100.0 * summary.failure_rate),
                summary.bound,
                format::short(100.0 * upper),
                if c.passed { "below" } else { "not below" },
                format::num(100.0 * max)
            );
        }
        checks.push(c);
    }
    if let Some(t) = mc.tracking_quantile {
        for (j, spread) in summary.joints.iter().enumerate() {
            let unit = units.get(j).copied().unwrap_or("rad");
            let mut c = Check::new(CheckKind::TrackingQuantile, Some(j + 1), unit);
            c.limit = Some(t.max);
            if summary.samples == 0 {
                none(&mut c);
                checks.push(c);
                continue;
            }
            let v = stats::quantile(
                &stats::sorted(samples.iter().map(|s| s.max_tracking_error[j])),
                t.q,
            );
            c.value = Some(v);
            c.passed = v.is_finite() && v <= t.max;
            c.message = if v.is_finite() {
                format!(
                    "{}: the {} quantile of the max tracking error over {} samples is {} {unit} {} {} {unit} (integration error up to {} {unit})",
                    spread.joint,
                    format::num(t.q),
                    summary.samples,
                    format::short(v),
                    if c.passed { "<=" } else { ">" },
                    format::short(t.max),
                    format::short(spread.integration_error)
                )
            } else {
                format!(
                    "{}: the {} quantile of the max tracking error over {} samples is not finite (it reaches a sample whose run diverged), so it cannot be shown within {} {unit}",
                    spread.joint,
                    format::num(t.q),
                    summary.samples,
                    format::short(t.max)
                )
            };
            checks.push(c);
        }
    }
    // A study that could not run fails, whatever it checks: its verdict is unknown.
    if summary.samples == 0 && checks.is_empty() {
        let mut c = Check::new(CheckKind::FailureRate, None, "");
        none(&mut c);
        checks.push(c);
    }
    checks
}

/// The study for people: what varied, the per-joint spread, failures with their bound, the
/// knob values that fail, the worst sample and how to replay it (`replay`, a command taking
/// the sample's index after it).
pub fn text(
    mc: &MonteCarlo,
    summary: &Summary,
    units: &[&str],
    partial: Option<&str>,
    replay: &str,
) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let (angle, _) = mc.angle;
    let _ = writeln!(
        out,
        "  montecarlo: {} of {} samples (seed {}){}",
        summary.samples,
        mc.samples,
        mc.seed,
        partial.map_or(String::new(), |p| format!(", shard {p}"))
    );
    for k in &mc.knobs {
        let unit = k.knob.unit(angle);
        let each: Vec<String> = k.each.iter().map(|d| d.describe(&unit)).collect();
        let shown = if k.each.len() > 1 && each.iter().all(|e| *e == each[0]) {
            format!("{} (each joint)", each[0])
        } else {
            each.join(", ")
        };
        let _ = writeln!(out, "    {}: {shown}", k.knob.name());
    }
    if mc.max_failure_rate.is_none() && mc.tracking_quantile.is_none() {
        let _ = writeln!(
            out,
            "    no study check is set ([montecarlo] max_failure_rate, tracking_quantile): the study is reported and does not decide the verdict"
        );
    }
    if summary.samples == 0 {
        return out;
    }
    let _ = writeln!(
        out,
        "    {:<27} {:>10} {:>10} {:>10} {:>10}",
        "per joint", "median", "p95", "p99", "max"
    );
    for (label, pick, torque) in [
        (
            "max |tracking error|",
            (|s: &JointSpread| s.max_tracking_error) as fn(&JointSpread) -> Quantiles,
            false,
        ),
        ("final error", |s: &JointSpread| s.final_error, false),
        ("peak |torque|", |s: &JointSpread| s.peak_torque, true),
    ] {
        for (j, s) in summary.joints.iter().enumerate() {
            let q = pick(s);
            let unit = match (units.get(j).copied().unwrap_or("rad"), torque) {
                ("m", true) => "N",
                (_, true) => "N m",
                (u, false) => u,
            };
            let _ = writeln!(
                out,
                "    {:<27} {:>10} {:>10} {:>10} {:>10}",
                format!("{label} {} [{unit}]", s.joint),
                format::short(q.median),
                format::short(q.p95),
                format::short(q.p99),
                format::short(q.max)
            );
        }
    }
    let _ = writeln!(
        out,
        "    failures: {} of {} ({} %); {}: {} %",
        summary.failures,
        summary.samples,
        format::num(100.0 * summary.failure_rate),
        summary.bound,
        format::short(100.0 * summary.failure_rate_upper)
    );
    let _ = writeln!(
        out,
        "    saturated: {} of {}; diverged: {}",
        summary.saturated, summary.samples, summary.diverged
    );
    for (name, count) in &summary.failed_checks {
        let _ = writeln!(out, "    failed in {count} samples: {name}");
    }
    if summary.failures > 0 {
        for k in &summary.knobs {
            let unit = k.knob.unit(angle);
            let unit = if unit.is_empty() {
                String::new()
            } else {
                format!(" {unit}")
            };
            let range = |r: Option<[f64; 2]>| {
                r.map_or("none".to_string(), |[lo, hi]| {
                    format!("{} to {}{unit}", format::short(lo), format::short(hi))
                })
            };
            let _ = writeln!(
                out,
                "    {}{}: failing samples {}; passing {}",
                k.knob.name(),
                k.joint.map_or(String::new(), |j| format!(" joint {j}")),
                range(k.failing),
                range(k.passing)
            );
        }
    }
    if let Some(w) = &summary.worst {
        let _ = writeln!(
            out,
            "    worst: sample {} (max tracking error {} at {}{}): {}",
            w.index,
            format::short(w.max_tracking_error),
            w.joint,
            if w.failed.is_empty() {
                String::new()
            } else {
                format!(", failed {}", w.failed.join(", "))
            },
            w.parameters.toml_lines().join("; ")
        );
        let _ = writeln!(out, "    replay it: {replay} {}", w.index);
    }
    out
}
