//! Scenario files: what the user asks armcheck to plan and check, read from TOML.
//!
//! A scenario names an arm (a planar chain of revolute joints), joint-space via points, optional
//! per-joint limits and the plan settings. Angles in the file are in the file's `angle_unit`
//! (`"rad"`, the default, or `"deg"`); everything returned from here is SI (rad, s, N m). Every
//! table rejects unknown keys, so a typo fails loudly. Errors name the file, line, column and
//! field at fault ([`ScenarioError`]); this module never panics on bad input.
//!
//! See the README for the format; `scenarios/` has one file per benchmark problem.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::model::{Arm, Link};
use crate::simulate::settings::{CheckSettings, Expectation, SimSettings};

/// A validated scenario, in SI units.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Scenario {
    /// Display name (the file stem unless the file gives `name`).
    pub name: String,
    /// Free text from the file.
    pub description: String,
    /// The arm.
    pub arm: Arm,
    /// Joint-space via points (rad), at least two, each with one angle per joint.
    pub points: Vec<Vec<f64>>,
    /// Per-joint limits.
    pub limits: Limits,
    /// Planner settings.
    pub plan: PlanSettings,
    /// Simulation settings.
    pub sim: SimSettings,
    /// Checks of a run.
    pub checks: CheckSettings,
    /// The file's text, as read (recorded with the run).
    #[serde(skip)]
    pub source: String,
}

impl Scenario {
    /// Number of joints.
    pub fn num_joints(&self) -> usize {
        self.arm.num_joints()
    }
}

/// Per-joint limits on |velocity| (rad/s), |acceleration| (rad/s²), |jerk| (rad/s³) and
/// |torque| (N m); `None` where a quantity is unlimited.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Limits {
    /// |velocity| (rad/s).
    pub velocity: Option<Vec<f64>>,
    /// |acceleration| (rad/s²).
    pub acceleration: Option<Vec<f64>>,
    /// |jerk| (rad/s³).
    pub jerk: Option<Vec<f64>>,
    /// |torque| (N m).
    pub torque: Option<Vec<f64>>,
}

/// What the planner minimises.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// Total time T = Σ h_i.
    #[default]
    Time,
}

/// Planner settings: the `[plan]` table. Defaults in [`PlanSettings::default`].
#[derive(Clone, Debug, PartialEq, Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlanSettings {
    /// What to minimise (default `"time"`).
    pub objective: Objective,
    /// Smallest allowed interval between knots, s (default 0.01).
    pub min_interval: f64,
    /// Number of starting points of the optimisation; the best converged plan wins (default 4).
    pub starts: usize,
    /// Seed of the random starts (default 0).
    pub seed: u64,
    /// SQP iteration limit per start and refinement round (default 200).
    pub max_iterations: usize,
    /// Torque sample points per segment in the optimisation, before adaptive refinement
    /// (default 4).
    pub torque_samples: usize,
    /// Fixed intervals (s): validate this plan instead of optimising (default: optimise).
    pub intervals: Option<Vec<f64>>,
    /// Fraction of every torque limit the plan leaves unused, as authority for the feedback
    /// (default 0): the plan keeps |τ| <= (1 - headroom) TAU while the actuators still
    /// saturate at TAU.
    pub torque_headroom: f64,
    /// Print the SQP's iterations to stderr (default false).
    pub trace: bool,
}

impl Default for PlanSettings {
    fn default() -> Self {
        Self {
            objective: Objective::Time,
            min_interval: 0.01,
            starts: 4,
            seed: 0,
            max_iterations: 200,
            torque_samples: 4,
            intervals: None,
            torque_headroom: 0.0,
            trace: false,
        }
    }
}

/// A scenario that cannot be used: where (file, line, column, field) and why.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line, 0 when unknown (I/O errors).
    pub line: usize,
    /// 1-based column, 0 when unknown.
    pub column: usize,
    /// Dotted path of the field at fault (`arm.links[1].mass`), empty for the whole file.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if self.line > 0 {
            write!(f, ":{}:{}", self.line, self.column)?;
        }
        if !self.field.is_empty() {
            write!(f, ": field `{}`", self.field)?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for ScenarioError {}

/// Angle unit of a scenario file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
enum AngleUnit {
    #[default]
    Rad,
    Deg,
}

impl AngleUnit {
    fn to_rad(self) -> f64 {
        match self {
            AngleUnit::Rad => 1.0,
            AngleUnit::Deg => std::f64::consts::PI / 180.0,
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: Option<String>,
    #[serde(default)]
    description: String,
    #[serde(default)]
    angle_unit: AngleUnit,
    arm: RawArm,
    path: RawPath,
    #[serde(default)]
    limits: RawLimits,
    #[serde(default)]
    plan: PlanSettings,
    #[serde(default)]
    sim: RawSim,
    #[serde(default)]
    checks: RawChecks,
}

#[derive(Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSim {
    enabled: Option<bool>,
    control_rate: Option<f64>,
    substeps: Option<usize>,
    natural_frequency: Option<f64>,
    damping_ratio: Option<f64>,
    settle_time: Option<f64>,
    mass_scale: Option<PerJoint>,
    inertia_scale: Option<PerJoint>,
    payload: Option<f64>,
    viscous_friction: Option<PerJoint>,
    coulomb_friction: Option<PerJoint>,
    position_noise: Option<f64>,
    velocity_noise: Option<f64>,
    initial_offset: Option<PerJoint>,
    seed: Option<u64>,
}

#[derive(Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawChecks {
    max_tracking_error: Option<f64>,
    rms_tracking_error: Option<f64>,
    final_error: Option<f64>,
    allow_saturation: Option<bool>,
    plan_limits: Option<bool>,
    expect: Option<Expectation>,
    expect_failures: Option<Vec<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawArm {
    #[serde(default)]
    gravity: f64,
    links: Vec<RawLink>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLink {
    length: f64,
    mass: f64,
    com: f64,
    inertia: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPath {
    points: Vec<Vec<f64>>,
}

#[derive(Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLimits {
    velocity: Option<PerJoint>,
    acceleration: Option<PerJoint>,
    jerk: Option<PerJoint>,
    torque: Option<PerJoint>,
}

/// A per-joint value: one number for every joint, or an array with one per joint.
enum PerJoint {
    All(f64),
    Each(Vec<f64>),
}

impl<'de> Deserialize<'de> for PerJoint {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = PerJoint;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number (for every joint) or an array of numbers, one per joint")
            }
            fn visit_f64<E>(self, v: f64) -> Result<PerJoint, E> {
                Ok(PerJoint::All(v))
            }
            fn visit_i64<E>(self, v: i64) -> Result<PerJoint, E> {
                Ok(PerJoint::All(v as f64))
            }
            fn visit_u64<E>(self, v: u64) -> Result<PerJoint, E> {
                Ok(PerJoint::All(v as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<PerJoint, A::Error> {
                let mut values = Vec::new();
                while let Some(v) = seq.next_element::<f64>()? {
                    values.push(v);
                }
                Ok(PerJoint::Each(values))
            }
        }
        d.deserialize_any(V)
    }
}

/// Reads and validates the scenario file at `path`.
pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
        file: path.to_path_buf(),
        line: 0,
        column: 0,
        field: String::new(),
        message: format!("cannot read the file: {e}"),
    })?;
    parse(&text, path)
}

/// Parses and validates scenario `text`; `path` names it in errors and gives the default name.
pub fn parse(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
    let located = |field: String, span: Option<std::ops::Range<usize>>, message: String| {
        let (line, column) = span.map_or((1, 1), |s| line_column(text, s.start));
        ScenarioError {
            file: path.to_path_buf(),
            line,
            column,
            field,
            message,
        }
    };
    let deserializer = toml::Deserializer::parse(text)
        .map_err(|e| located(String::new(), e.span(), e.message().to_string()))?;
    let raw: RawScenario = serde_path_to_error::deserialize(deserializer).map_err(|e| {
        let field = e.path().to_string();
        let field = if field == "." { String::new() } else { field };
        let inner = e.into_inner();
        located(field, inner.span(), inner.message().to_string())
    })?;
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    Validator { text, path }.scenario(raw, stem)
}

/// Line and column (1-based, in characters) of byte `offset` in `text`.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// A step of a field path.
#[derive(Clone)]
enum Step<'a> {
    Key(&'a str),
    Index(usize),
}

/// Semantic checks of a parsed file; errors are located by looking the field up in the text.
struct Validator<'a> {
    text: &'a str,
    path: &'a Path,
}

impl Validator<'_> {
    fn error(&self, steps: &[Step], message: String) -> ScenarioError {
        let mut field = String::new();
        for step in steps {
            match step {
                Step::Key(k) => {
                    if !field.is_empty() {
                        field.push('.');
                    }
                    field.push_str(k);
                }
                Step::Index(i) => field.push_str(&format!("[{i}]")),
            }
        }
        let (line, column) = self
            .span_of(steps)
            .map_or((1, 1), |s| line_column(self.text, s));
        ScenarioError {
            file: self.path.to_path_buf(),
            line,
            column,
            field,
            message,
        }
    }

    /// Byte offset of the deepest part of `steps` present in the document.
    fn span_of(&self, steps: &[Step]) -> Option<usize> {
        let root = toml::de::DeValue::Table(toml::de::DeTable::parse(self.text).ok()?.into_inner());
        let mut node = &root;
        let mut best = None;
        for step in steps {
            let next = match step {
                Step::Key(k) => node.get(*k),
                Step::Index(i) => node.get(*i),
            };
            match next {
                Some(n) => {
                    node = n.get_ref();
                    best = Some(n.span().start);
                }
                None => break,
            }
        }
        best
    }

    fn scenario(&self, raw: RawScenario, stem: String) -> Result<Scenario, ScenarioError> {
        use Step::{Index, Key};
        let unit = raw.angle_unit.to_rad();
        let gravity = raw.arm.gravity;
        if !(gravity.is_finite() && gravity >= 0.0) {
            return Err(self.error(
                &[Key("arm"), Key("gravity")],
                format!(
                    "gravity must be a finite magnitude >= 0 m/s^2 (acting along -y), got {gravity}"
                ),
            ));
        }
        if raw.arm.links.is_empty() {
            return Err(self.error(
                &[Key("arm"), Key("links")],
                "the arm needs at least one link".into(),
            ));
        }
        let mut links = Vec::new();
        for (i, l) in raw.arm.links.iter().enumerate() {
            let at = |f| [Key("arm"), Key("links"), Index(i), Key(f)];
            let checks = [
                ("length", l.length, l.length > 0.0, "a length > 0 m"),
                ("mass", l.mass, l.mass >= 0.0, "a mass >= 0 kg"),
                ("com", l.com, true, "a finite distance in m"),
                (
                    "inertia",
                    l.inertia,
                    l.inertia >= 0.0,
                    "an inertia >= 0 kg m^2",
                ),
            ];
            for (field, value, ok, what) in checks {
                if !(ok && value.is_finite()) {
                    return Err(self.error(&at(field), format!("expected {what}, got {value}")));
                }
            }
            links.push(Link {
                length: l.length,
                mass: l.mass,
                com: l.com,
                inertia: l.inertia,
            });
        }
        let n = links.len();
        let points = &raw.path.points;
        if points.len() < 2 {
            return Err(self.error(
                &[Key("path"), Key("points")],
                format!("a path needs at least 2 points, got {}", points.len()),
            ));
        }
        for (k, p) in points.iter().enumerate() {
            let at = [Key("path"), Key("points"), Index(k)];
            if p.len() != n {
                return Err(self.error(
                    &at,
                    format!(
                        "point {} has {} angles but the arm has {n} joints",
                        k + 1,
                        p.len()
                    ),
                ));
            }
            if let Some(j) = p.iter().position(|v| !v.is_finite()) {
                let mut at = at.to_vec();
                at.push(Index(j));
                return Err(self.error(&at, "angles must be finite".into()));
            }
        }
        let points = points
            .iter()
            .map(|p| p.iter().map(|v| v * unit).collect())
            .collect();
        let limit = |name: &'static str, value: &Option<PerJoint>, scale: f64, unit_name: &str| {
            let Some(value) = value else { return Ok(None) };
            let at = [Key("limits"), Key(name)];
            let values = match value {
                PerJoint::All(v) => vec![*v; n],
                PerJoint::Each(v) if v.len() == n => v.clone(),
                PerJoint::Each(v) => {
                    return Err(self.error(
                        &at,
                        format!(
                            "{} values given for {n} joints; give one per joint or a single number",
                            v.len()
                        ),
                    ));
                }
            };
            if let Some(j) = values.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(self.error(
                    &at,
                    format!(
                        "joint {} limit must be > 0 {unit_name} and finite, got {}",
                        j + 1,
                        values[j]
                    ),
                ));
            }
            Ok(Some(values.iter().map(|v| v * scale).collect()))
        };
        let angle = match raw.angle_unit {
            AngleUnit::Rad => "rad",
            AngleUnit::Deg => "deg",
        };
        let limits = Limits {
            velocity: limit(
                "velocity",
                &raw.limits.velocity,
                unit,
                &format!("{angle}/s"),
            )?,
            acceleration: limit(
                "acceleration",
                &raw.limits.acceleration,
                unit,
                &format!("{angle}/s^2"),
            )?,
            jerk: limit("jerk", &raw.limits.jerk, unit, &format!("{angle}/s^3"))?,
            torque: limit("torque", &raw.limits.torque, 1.0, "N m")?,
        };
        let plan = raw.plan;
        if !(plan.min_interval.is_finite() && plan.min_interval > 0.0) {
            return Err(self.error(
                &[Key("plan"), Key("min_interval")],
                format!(
                    "must be a positive number of seconds, got {}",
                    plan.min_interval
                ),
            ));
        }
        if plan.starts == 0 {
            return Err(self.error(
                &[Key("plan"), Key("starts")],
                "at least one start is needed".into(),
            ));
        }
        if plan.max_iterations == 0 {
            return Err(self.error(
                &[Key("plan"), Key("max_iterations")],
                "must be at least 1".into(),
            ));
        }
        if !(0.0..1.0).contains(&plan.torque_headroom) {
            return Err(self.error(
                &[Key("plan"), Key("torque_headroom")],
                format!("must be a fraction in [0, 1), got {}", plan.torque_headroom),
            ));
        }
        if plan.torque_samples == 0 {
            return Err(self.error(
                &[Key("plan"), Key("torque_samples")],
                "must be at least 1".into(),
            ));
        }
        if let Some(h) = &plan.intervals {
            let needed = raw.path.points.len() + 1;
            if h.len() != needed {
                return Err(self.error(
                    &[Key("plan"), Key("intervals")],
                    format!(
                        "{} points need {needed} intervals (two of them to the virtual knots), got {}",
                        raw.path.points.len(),
                        h.len()
                    ),
                ));
            }
            if let Some(i) = h.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(self.error(
                    &[Key("plan"), Key("intervals"), Index(i)],
                    format!(
                        "intervals must be positive numbers of seconds, got {}",
                        h[i]
                    ),
                ));
            }
        }
        let sim = self.sim(&raw.sim, n, unit)?;
        let checks = self.checks(&raw.checks, unit)?;
        Ok(Scenario {
            name: raw.name.unwrap_or(stem),
            description: raw.description,
            arm: Arm { links, gravity },
            points,
            limits,
            plan,
            sim,
            checks,
            source: self.text.to_string(),
        })
    }

    /// A per-joint value at `at`: one number for all joints or one per joint, each satisfying
    /// `ok` (described by `what`), times `scale`.
    fn per_joint(
        &self,
        at: &[Step],
        value: &Option<PerJoint>,
        n: usize,
        default: f64,
        scale: f64,
        ok: fn(f64) -> bool,
        what: &str,
    ) -> Result<Vec<f64>, ScenarioError> {
        let values = match value {
            None => return Ok(vec![default; n]),
            Some(PerJoint::All(v)) => vec![*v; n],
            Some(PerJoint::Each(v)) if v.len() == n => v.clone(),
            Some(PerJoint::Each(v)) => {
                return Err(self.error(
                    at,
                    format!(
                        "{} values given for {n} joints; give one per joint or a single number",
                        v.len()
                    ),
                ));
            }
        };
        if let Some(j) = values.iter().position(|v| !(v.is_finite() && ok(*v))) {
            return Err(self.error(
                at,
                format!("joint {}: expected {what}, got {}", j + 1, values[j]),
            ));
        }
        Ok(values.iter().map(|v| v * scale).collect())
    }

    /// A scalar at `at` satisfying `ok`, or `default`.
    fn scalar(
        &self,
        at: &[Step],
        value: Option<f64>,
        default: f64,
        ok: fn(f64) -> bool,
        what: &str,
    ) -> Result<f64, ScenarioError> {
        match value {
            None => Ok(default),
            Some(v) if v.is_finite() && ok(v) => Ok(v),
            Some(v) => Err(self.error(at, format!("expected {what}, got {v}"))),
        }
    }

    fn sim(&self, raw: &RawSim, n: usize, unit: f64) -> Result<SimSettings, ScenarioError> {
        use Step::Key;
        let d = SimSettings::new(n);
        let at = |f| [Key("sim"), Key(f)];
        let positive = |v: f64| v > 0.0;
        let non_negative = |v: f64| v >= 0.0;
        let substeps = raw.substeps.unwrap_or(d.substeps);
        if substeps == 0 {
            return Err(self.error(&at("substeps"), "at least one substep is needed".into()));
        }
        Ok(SimSettings {
            enabled: raw.enabled.unwrap_or(d.enabled),
            control_rate: self.scalar(
                &at("control_rate"),
                raw.control_rate,
                d.control_rate,
                positive,
                "a rate > 0 Hz",
            )?,
            substeps,
            natural_frequency: self.scalar(
                &at("natural_frequency"),
                raw.natural_frequency,
                d.natural_frequency,
                positive,
                "a frequency > 0 rad/s",
            )?,
            damping_ratio: self.scalar(
                &at("damping_ratio"),
                raw.damping_ratio,
                d.damping_ratio,
                positive,
                "a damping ratio > 0",
            )?,
            settle_time: self.scalar(
                &at("settle_time"),
                raw.settle_time,
                d.settle_time,
                non_negative,
                "a time >= 0 s",
            )?,
            mass_scale: self.per_joint(
                &at("mass_scale"),
                &raw.mass_scale,
                n,
                1.0,
                1.0,
                positive,
                "a scale factor > 0",
            )?,
            inertia_scale: self.per_joint(
                &at("inertia_scale"),
                &raw.inertia_scale,
                n,
                1.0,
                1.0,
                non_negative,
                "a scale factor >= 0",
            )?,
            payload: self.scalar(
                &at("payload"),
                raw.payload,
                d.payload,
                non_negative,
                "a mass >= 0 kg",
            )?,
            viscous_friction: self.per_joint(
                &at("viscous_friction"),
                &raw.viscous_friction,
                n,
                0.0,
                1.0,
                non_negative,
                "a coefficient >= 0 N m s/rad",
            )?,
            coulomb_friction: self.per_joint(
                &at("coulomb_friction"),
                &raw.coulomb_friction,
                n,
                0.0,
                1.0,
                non_negative,
                "a torque >= 0 N m",
            )?,
            position_noise: self.scalar(
                &at("position_noise"),
                raw.position_noise,
                0.0,
                non_negative,
                "a standard deviation >= 0",
            )? * unit,
            velocity_noise: self.scalar(
                &at("velocity_noise"),
                raw.velocity_noise,
                0.0,
                non_negative,
                "a standard deviation >= 0",
            )? * unit,
            initial_offset: self.per_joint(
                &at("initial_offset"),
                &raw.initial_offset,
                n,
                0.0,
                unit,
                |_| true,
                "a finite angle",
            )?,
            seed: raw.seed.unwrap_or(d.seed),
        })
    }

    fn checks(&self, raw: &RawChecks, unit: f64) -> Result<CheckSettings, ScenarioError> {
        use Step::Key;
        let d = CheckSettings::default();
        let at = |f| [Key("checks"), Key(f)];
        let positive = |v: f64| v > 0.0;
        let bound = |f: &'static str, v: Option<f64>| -> Result<Option<f64>, ScenarioError> {
            v.map(|v| {
                self.scalar(&at(f), Some(v), 0.0, positive, "an angle > 0")
                    .map(|v| v * unit)
            })
            .transpose()
        };
        let expect_failures = raw.expect_failures.clone().unwrap_or_default();
        let expect = raw.expect.unwrap_or(d.expect);
        if !expect_failures.is_empty() && expect == Expectation::Pass {
            return Err(self.error(
                &at("expect_failures"),
                "expected failures need `expect = \"fail\"`".into(),
            ));
        }
        Ok(CheckSettings {
            max_tracking_error: bound("max_tracking_error", raw.max_tracking_error)?
                .unwrap_or(d.max_tracking_error),
            rms_tracking_error: bound("rms_tracking_error", raw.rms_tracking_error)?,
            final_error: bound("final_error", raw.final_error)?.or(d.final_error),
            allow_saturation: raw.allow_saturation.unwrap_or(d.allow_saturation),
            plan_limits: raw.plan_limits.unwrap_or(d.plan_limits),
            expect,
            expect_failures,
        })
    }
}
