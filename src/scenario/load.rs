//! Scenario files: TOML, validated table by table into a [`Scenario`]. Every table rejects
//! unknown keys, so a typo fails loudly; errors name the file, line, column and field at fault
//! ([`ScenarioError`]); this module never panics on bad input.

use std::fmt;
use std::path::Path;

use serde::Deserialize;

use crate::bounds;
use crate::check::{CheckSelector, CheckSettings, Expectation};
use crate::format;
use crate::limits::{Limits, Quantity};
use crate::model::urdf::{self, UrdfLimits};
use crate::model::{Arm, Link};
use crate::montecarlo::{Distribution, Knob, KnobDistribution, MonteCarlo, TrackingQuantile};
use crate::scenario::{PlanSettings, Scenario, ScenarioError};
use crate::settings::FieldError;
use crate::simulate::settings::SimSettings;
use crate::trajectory::file::{Format, TrajectorySource};

/// Per joint, what its URDF says of its limits (empty for a planar arm).
type UrdfLimitsPerJoint = Vec<UrdfLimits>;

/// An arm with what its URDF says of limits, visuals and joint dynamics, and the notes of its
/// loading (empty and `None` for a planar arm).
struct LoadedArm {
    arm: Arm,
    limits: UrdfLimitsPerJoint,
    visuals: Option<urdf::ArmVisuals>,
    /// Per joint, the URDF's `<dynamics>` damping and friction.
    dynamics: Vec<[f64; 2]>,
    /// The URDF's moving joints off the chain, locked.
    locked: Vec<urdf::LockedJoint>,
    notes: Vec<String>,
}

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
#[serde(deny_unknown_fields, expecting = "a scenario table")]
struct RawScenario {
    name: Option<String>,
    #[serde(default)]
    description: String,
    #[serde(default)]
    angle_unit: AngleUnit,
    arm: RawArm,
    path: Option<RawPath>,
    trajectory: Option<RawTrajectory>,
    #[serde(default)]
    limits: RawLimits,
    plan: Option<PlanSettings>,
    #[serde(default)]
    sim: RawSim,
    #[serde(default)]
    checks: RawChecks,
    montecarlo: Option<RawMonteCarlo>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, expecting = "a table of Monte Carlo settings")]
struct RawMonteCarlo {
    samples: usize,
    seed: Option<u64>,
    max_failure_rate: Option<f64>,
    tracking_quantile: Option<RawQuantile>,
    mass_scale: Option<RawDistribution>,
    inertia_scale: Option<RawDistribution>,
    payload: Option<RawDistribution>,
    viscous_friction: Option<RawDistribution>,
    coulomb_friction: Option<RawDistribution>,
    position_noise: Option<RawDistribution>,
    velocity_noise: Option<RawDistribution>,
    initial_offset: Option<RawDistribution>,
    delay: Option<RawDistribution>,
}

#[derive(Deserialize)]
#[serde(
    deny_unknown_fields,
    expecting = "a table `{ q = 0.99, max = 1e-3 }` (the quantile and its bound)"
)]
struct RawQuantile {
    q: f64,
    max: f64,
}

/// A knob's distribution: one (for every joint of a per-joint knob), or one per joint.
enum RawDistribution {
    All(Distribution),
    Each(Vec<Distribution>),
}

/// `{ uniform = [a, b] }`, `{ normal = [mean, sigma] }` or a number (fixed).
struct RawDraw(Distribution);

impl<'de> Deserialize<'de> for RawDraw {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = RawDraw;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a distribution `{ uniform = [a, b] }` or `{ normal = [mean, sigma] }`, or a number")
            }
            fn visit_f64<E>(self, v: f64) -> Result<RawDraw, E> {
                Ok(RawDraw(Distribution::Fixed(v)))
            }
            fn visit_i64<E>(self, v: i64) -> Result<RawDraw, E> {
                Ok(RawDraw(Distribution::Fixed(v as f64)))
            }
            fn visit_u64<E>(self, v: u64) -> Result<RawDraw, E> {
                Ok(RawDraw(Distribution::Fixed(v as f64)))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<RawDraw, A::Error> {
                const KINDS: &[&str] = &["uniform", "normal"];
                let Some(kind) = map.next_key::<String>()? else {
                    return Err(serde::de::Error::custom(
                        "an empty table: give `uniform = [a, b]` or `normal = [mean, sigma]`",
                    ));
                };
                let pair: [f64; 2] = match kind.as_str() {
                    "uniform" | "normal" => map.next_value()?,
                    other => return Err(serde::de::Error::unknown_variant(other, KINDS)),
                };
                if let Some(more) = map.next_key::<String>()? {
                    return Err(serde::de::Error::custom(format!(
                        "`{more}` beside `{kind}`: give one distribution, `uniform = [a, b]` or `normal = [mean, sigma]`"
                    )));
                }
                Ok(RawDraw(if kind == "uniform" {
                    Distribution::Uniform(pair)
                } else {
                    Distribution::Normal(pair)
                }))
            }
        }
        d.deserialize_any(V)
    }
}

impl<'de> Deserialize<'de> for RawDistribution {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = RawDistribution;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a distribution `{ uniform = [a, b] }` or `{ normal = [mean, sigma] }` (or a number), or an array of them, one per joint")
            }
            fn visit_f64<E>(self, v: f64) -> Result<RawDistribution, E> {
                Ok(RawDistribution::All(Distribution::Fixed(v)))
            }
            fn visit_i64<E>(self, v: i64) -> Result<RawDistribution, E> {
                Ok(RawDistribution::All(Distribution::Fixed(v as f64)))
            }
            fn visit_u64<E>(self, v: u64) -> Result<RawDistribution, E> {
                Ok(RawDistribution::All(Distribution::Fixed(v as f64)))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                map: A,
            ) -> Result<RawDistribution, A::Error> {
                let RawDraw(d) =
                    RawDraw::deserialize(serde::de::value::MapAccessDeserializer::new(map))?;
                Ok(RawDistribution::All(d))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<RawDistribution, A::Error> {
                let mut each = Vec::new();
                while let Some(RawDraw(d)) = seq.next_element()? {
                    each.push(d);
                }
                Ok(RawDistribution::Each(each))
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Default, Deserialize)]
#[serde(deny_unknown_fields, expecting = "a table of simulation settings")]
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
    delay: Option<usize>,
    urdf_dynamics: Option<bool>,
}

#[derive(Default, Deserialize)]
#[serde(deny_unknown_fields, expecting = "a table of checks")]
struct RawChecks {
    max_tracking_error: Option<f64>,
    rms_tracking_error: Option<f64>,
    final_error: Option<f64>,
    allow_saturation: Option<bool>,
    plan_limits: Option<bool>,
    certify: Option<bool>,
    expect: Option<Expectation>,
    expect_failures: Option<Vec<String>>,
    path_tolerance: Option<PerJoint>,
    goal_tolerance: Option<PerJoint>,
    goal_time: Option<f64>,
    stopped_velocity_tolerance: Option<f64>,
}

#[derive(Deserialize)]
#[serde(
    deny_unknown_fields,
    expecting = "a table with `links` or `urdf` (and optionally `gravity`)"
)]
struct RawArm {
    gravity: Option<RawGravity>,
    armature: Option<PerJoint>,
    links: Option<Vec<RawLink>>,
    urdf: Option<String>,
    base_link: Option<String>,
    tip_link: Option<String>,
    packages: Option<Vec<String>>,
    locked: Option<std::collections::BTreeMap<String, f64>>,
    beyond_tip: Option<urdf::BeyondTip>,
}

/// Gravity: a magnitude along -y (planar links) or -z (URDF), or a vector in the base frame.
#[derive(Deserialize)]
#[serde(untagged, expecting = "a number (m/s^2) or a vector [x, y, z] (m/s^2)")]
enum RawGravity {
    Magnitude(f64),
    Vector([f64; 3]),
}

#[derive(Deserialize)]
#[serde(
    deny_unknown_fields,
    expecting = "a link: a table with `length`, `mass`, `com` and `inertia`"
)]
struct RawLink {
    length: f64,
    mass: f64,
    com: f64,
    inertia: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, expecting = "a table with `points`")]
struct RawPath {
    points: Vec<Vec<f64>>,
}

/// `[trajectory]`: a trajectory file to validate instead of a path to plan.
#[derive(Deserialize)]
#[serde(deny_unknown_fields, expecting = "a table with `file`")]
struct RawTrajectory {
    file: String,
    format: Option<Format>,
    topic: Option<String>,
    index: Option<usize>,
    #[serde(default)]
    joints: std::collections::BTreeMap<String, String>,
    #[serde(default)]
    ignore: Vec<String>,
    #[serde(default)]
    allow_nonzero_velocity_at_trajectory_end: bool,
}

#[derive(Default, Deserialize)]
#[serde(deny_unknown_fields, expecting = "a table of limits")]
struct RawLimits {
    velocity: Option<PerJoint>,
    acceleration: Option<PerJoint>,
    jerk: Option<PerJoint>,
    torque: Option<PerJoint>,
    position: Option<RawPosition>,
}

/// Position limits: one `[lower, upper]` for every joint, or one per joint.
#[derive(Deserialize)]
#[serde(
    untagged,
    expecting = "a pair [lower, upper] for every joint, or a list of one pair per joint"
)]
enum RawPosition {
    All([f64; 2]),
    Each(Vec<[f64; 2]>),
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
    let whole_file = |message: String| ScenarioError {
        file: path.to_path_buf(),
        line: 0,
        column: 0,
        field: String::new(),
        message,
    };
    let size = std::fs::metadata(path)
        .map_err(|e| whole_file(format!("cannot read the file: {e}")))?
        .len();
    if size > bounds::MAX_FILE_BYTES {
        return Err(whole_file(format!(
            "the file is {size} bytes, more than the {} a scenario may have",
            bounds::MAX_FILE_BYTES
        )));
    }
    let bytes =
        std::fs::read(path).map_err(|e| whole_file(format!("cannot read the file: {e}")))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        whole_file(format!(
            "the file is not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        ))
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
    let deserializer = toml::Deserializer::parse(text).map_err(|e| {
        let span = e.span();
        let (field, message) = syntax_message(text, span.clone(), e.message());
        located(field, span, message)
    })?;
    let raw: RawScenario = serde_path_to_error::deserialize(deserializer).map_err(|e| {
        let field = e.path().to_string();
        let field = if field == "." { String::new() } else { field };
        let inner = e.into_inner();
        located(field, inner.span(), plain_words(inner.message()))
    })?;
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    Validator { text, path }.scenario(raw, stem)
}

/// A TOML syntax error in the product's words, with the field it is in where that can be
/// told from the text: duplicate keys and tables are named, with where they were first set; a
/// value that is not a TOML value says what values look like.
fn syntax_message(
    text: &str,
    span: Option<std::ops::Range<usize>>,
    message: &str,
) -> (String, String) {
    let Some(span) = span else {
        return (String::new(), format!("not valid TOML: {}", message.trim()));
    };
    let start = floor_boundary(text, span.start);
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[start..].find('\n').map_or(text.len(), |i| start + i);
    let line = &text[line_start..line_end];
    let line_no = text[..line_start].matches('\n').count() + 1;
    let table = table_above(text, line_start);
    let header = is_header(line);
    let own_key = (!header)
        .then(|| line_key(line))
        .flatten()
        .map(str::to_string);
    // A value still open at the error (an array or inline table not closed) owns the error,
    // whatever the parser stumbled on after it; else the line's own key.
    let open = open_value_key(text, line_start);
    let header = header && open.is_none();
    let table = open.as_ref().map_or(table, |(t, ..)| t.clone());
    // Where the value of the key that owns the error starts.
    let value_start = open.as_ref().map(|(.., v)| *v).or_else(|| {
        own_key
            .as_ref()
            .and_then(|_| line.find('=').map(|i| line_start + i + 1))
    });
    let key = open.map(|(_, k, _)| k).or_else(|| own_key.clone());
    let own_key = own_key.filter(|k| Some(k) == key.as_ref());
    let field = match (&key, table.is_empty()) {
        (Some(k), false) => format!("{table}.{k}"),
        (Some(k), true) => k.clone(),
        (None, _) if header => header_name(line.trim()).to_string(),
        (None, _) => String::new(),
    };
    let lower = message.to_lowercase();
    let message = if lower.contains("duplicate") {
        if header {
            let name = header_name(line.trim());
            let first = text
                .lines()
                .enumerate()
                .find(|(_, l)| is_header(l) && header_name(l.trim()) == name)
                .map(|(i, _)| i + 1)
                .filter(|&i| i != line_no);
            format!(
                "the table `{name}` is defined twice{}; merge the two",
                first.map_or(String::new(), |i| format!(" (first on line {i})"))
            )
        } else if let Some(inner) = value_start
            .filter(|&v| v < start)
            .and_then(|v| inline_duplicate(text, v, start))
        {
            // A key repeated inside an inline table: name it and the table it is in.
            let owner = field.clone();
            let field = format!("{owner}{}.{}", inner.path, inner.key);
            let first = inner.first.map_or(String::new(), |at| {
                let (l, c) = line_column(text, at);
                format!(" (first set on line {l}, column {c})")
            });
            return (
                field,
                format!(
                    "duplicate key `{}` in `{owner}{}`{first}: each key may be set once",
                    inner.key, inner.path
                ),
            );
        } else {
            let name = key.clone().unwrap_or_else(|| "?".into());
            let first = text[..line_start]
                .lines()
                .enumerate()
                .filter(|(_, l)| line_key(l) == Some(name.as_str()))
                .map(|(i, _)| i + 1)
                .last();
            format!(
                "duplicate key `{name}`{}{}: each key may be set once",
                if table.is_empty() {
                    String::new()
                } else {
                    format!(" in table `{table}`")
                },
                first.map_or(String::new(), |i| format!(" (first set on line {i})"))
            )
        }
    } else if own_key.is_some() {
        let value = line.split_once('=').map_or("", |(_, v)| v);
        let value = value.split('#').next().unwrap_or("").trim();
        if value.is_empty() {
            "no value after `=`: give a number, a quoted string, true or false, an array `[...]` or a table `{...}`".to_string()
        } else if !value.starts_with(|c: char| c.is_alphabetic()) {
            format!("not valid TOML: {}", message.trim())
        } else {
            format!(
                "`{}` is not a value: give a number, a quoted string, true or false, an array `[...]` or a table `{{...}}`",
                value.chars().take(40).collect::<String>()
            )
        }
    } else {
        format!("not valid TOML: {}", message.trim())
    };
    (field, message)
}

/// The key a `key = value` line sets (unquoted), if it is one.
fn line_key(line: &str) -> Option<&str> {
    let (k, _) = line.split_once('=')?;
    let key = k.trim().trim_matches('"');
    (!key.is_empty() && !key.contains(['[', '{', ','])).then_some(key)
}

/// The table byte `at` is in: the last `[header]` before it (empty for the top level).
fn table_above(text: &str, at: usize) -> String {
    text[..at]
        .lines()
        .rev()
        .find(|l| is_header(l))
        .map(|l| header_name(l.trim()).to_string())
        .unwrap_or_default()
}

/// The table and key of the last key before `line_start` if its value is still open there
/// (more `[` or `{` than closed, outside strings and comments), and where its value starts.
fn open_value_key(text: &str, line_start: usize) -> Option<(String, String, usize)> {
    let mut end = line_start;
    while end > 0 {
        // The line before `end` (which starts a line): text[offset..end - 1].
        let offset = text[..end - 1].rfind('\n').map_or(0, |i| i + 1);
        let l = &text[offset..end - 1];
        end = offset;
        let Some(key) = line_key(l) else { continue };
        let value_start = offset + l.find('=').map_or(0, |i| i + 1);
        let mut depth = 0i32;
        let (mut in_string, mut in_comment) = (false, false);
        for c in text[value_start..line_start.max(value_start)].chars() {
            match c {
                '\n' => in_comment = false,
                _ if in_comment => {}
                '"' => in_string = !in_string,
                _ if in_string => {}
                '#' => in_comment = true,
                '[' | '{' => depth += 1,
                ']' | '}' => depth -= 1,
                _ => {}
            }
        }
        // Keyed by the table the key is in (a `[name]` line inside the open value is not one).
        return (depth > 0).then(|| (table_above(text, offset), key.to_string(), value_start));
    }
    None
}

/// A key repeated inside an inline table of a value.
struct InlineDuplicate {
    /// From the value to the inline table that holds the key: `[1]`, `.a[0]`.
    path: String,
    /// The key.
    key: String,
    /// Where the table first set it.
    first: Option<usize>,
}

/// The inline-table key at byte `at` of the value that starts at `value_start`, the path to
/// its table, and where that table first set the key: a walk over arrays (by index) and
/// inline tables (by key), outside strings and comments.
fn inline_duplicate(text: &str, value_start: usize, at: usize) -> Option<InlineDuplicate> {
    enum Frame {
        Array(usize),
        /// The key whose value is being read, and every key set so far, with its offset.
        Table(Option<String>, Vec<(String, usize)>),
    }
    let bare = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
    let key_at = |i: usize| -> Option<(String, usize)> {
        let rest = &text[i..];
        if let Some(q) = rest.strip_prefix('"') {
            return q.find('"').map(|e| (q[..e].to_string(), i));
        }
        let end = rest.find(|c: char| !bare(c)).unwrap_or(rest.len());
        (end > 0).then(|| (rest[..end].to_string(), i))
    };
    let mut frames: Vec<Frame> = Vec::new();
    let (mut in_string, mut in_comment, mut escaped) = (false, false, false);
    // Where the current key of the innermost table started.
    let mut key_start: Option<usize> = None;
    let value = &text[value_start..at];
    for (k, c) in value.char_indices() {
        let i = value_start + k;
        if in_comment {
            in_comment = c != '\n';
            continue;
        }
        if in_string {
            match c {
                '\\' if !escaped => escaped = true,
                '"' if !escaped => in_string = false,
                _ => escaped = false,
            }
            continue;
        }
        let expecting_key = matches!(frames.last(), Some(Frame::Table(None, _)));
        match c {
            '#' => in_comment = true,
            '"' if expecting_key && key_start.is_none() => key_start = Some(i),
            '"' => in_string = true,
            '[' => frames.push(Frame::Array(0)),
            '{' => {
                frames.push(Frame::Table(None, Vec::new()));
                key_start = None;
            }
            ']' | '}' => {
                frames.pop();
            }
            ',' => match frames.last_mut() {
                Some(Frame::Array(n)) => *n += 1,
                Some(Frame::Table(key, _)) => {
                    *key = None;
                    key_start = None;
                }
                None => {}
            },
            '=' => {
                if let (Some(Frame::Table(key, seen)), Some((name, offset))) =
                    (frames.last_mut(), key_start.take().and_then(key_at))
                {
                    seen.push((name.clone(), offset));
                    *key = Some(name);
                }
            }
            c if expecting_key && key_start.is_none() && bare(c) => key_start = Some(i),
            _ => {}
        }
    }
    let (key, _) = key_at(at)?;
    let Some(Frame::Table(None, seen)) = frames.last() else {
        return None;
    };
    let first = seen.iter().find(|(k, _)| *k == key).map(|(_, o)| *o);
    let mut path = String::new();
    for f in &frames[..frames.len() - 1] {
        match f {
            Frame::Array(n) => path.push_str(&format!("[{n}]")),
            Frame::Table(Some(k), _) => path.push_str(&format!(".{k}")),
            Frame::Table(None, _) => {}
        }
    }
    Some(InlineDuplicate { path, key, first })
}

/// Whether `line` is a table header, `[name]` or `[[name]]` (not a line of an array).
fn is_header(line: &str) -> bool {
    let t = line.trim_start();
    t.starts_with('[')
        && header_name(t)
            .chars()
            .next()
            .is_some_and(|c| c.is_alphabetic() || c == '_' || c == '"')
}

/// `name` of a `[name]` or `[[name]]` header line (comments dropped).
fn header_name(line: &str) -> &str {
    let line = line.split('#').next().unwrap_or("").trim();
    line.trim_matches(|c| c == '[' || c == ']').trim()
}

/// The largest char boundary of `text` at or before `i`.
fn floor_boundary(text: &str, i: usize) -> usize {
    let mut i = i.min(text.len());
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// A deserialisation message without Rust's type names: `invalid type: string "x", expected
/// f64` becomes `expected a number, found the string "x"`.
fn plain_words(message: &str) -> String {
    let replace = [
        ("expected f64", "expected a number"),
        ("expected usize", "expected a whole number >= 0"),
        ("expected u64", "expected a whole number >= 0"),
        ("expected i64", "expected a whole number"),
        ("expected a boolean", "expected true or false"),
        ("expected a string", "expected a quoted string"),
        ("expected a sequence", "expected an array `[...]`"),
        ("expected a map", "expected a table"),
        ("wanted string or table", "expected a quoted string"),
        ("invalid type: floating point", "found the number"),
        ("invalid type: integer", "found the whole number"),
        ("invalid type: string", "found the string"),
        ("invalid type: boolean", "found"),
        ("invalid type: sequence", "found an array"),
        ("invalid type: map", "found a table"),
        ("invalid value: integer", "found"),
        ("invalid length", "found a length of"),
        ("unknown variant", "unknown value"),
    ];
    let mut out = message.trim().to_string();
    for (from, to) in replace {
        out = out.replace(from, to);
    }
    // `found X, expected Y` reads better as `expected Y, found X`.
    if let Some((found, expected)) = out.split_once(", expected ")
        && found.starts_with("found")
    {
        out = format!("expected {expected}, {found}");
    }
    out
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
            .lookup(steps)
            .0
            .map_or((1, 1), |s| line_column(self.text, s));
        ScenarioError {
            file: self.path.to_path_buf(),
            line,
            column,
            field,
            message,
        }
    }

    /// Where `steps` leads in the document: the byte offset of its deepest part present, and
    /// whether the whole path is there and is an array.
    fn lookup(&self, steps: &[Step]) -> (Option<usize>, bool) {
        let Ok(table) = toml::de::DeTable::parse(self.text) else {
            return (None, false);
        };
        let root = toml::de::DeValue::Table(table.into_inner());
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
                None => return (best, false),
            }
        }
        (best, matches!(node, toml::de::DeValue::Array(_)))
    }

    /// The error of a settings table's field, located in the file (at the array element when
    /// the file gives an array, at the one number otherwise).
    fn field_error(&self, table: &str, e: FieldError) -> ScenarioError {
        let mut steps = vec![Step::Key(table), Step::Key(e.field)];
        if let Some(i) = e.index
            && self.lookup(&steps).1
        {
            steps.push(Step::Index(i));
        }
        self.error(&steps, e.message)
    }

    fn scenario(&self, raw: RawScenario, stem: String) -> Result<Scenario, ScenarioError> {
        use Step::{Index, Key};
        let unit = raw.angle_unit.to_rad();
        let angle = match raw.angle_unit {
            AngleUnit::Rad => "rad",
            AngleUnit::Deg => "deg",
        };
        let LoadedArm {
            mut arm,
            limits: urdf_limits,
            visuals,
            dynamics: urdf_dynamics,
            locked,
            mut notes,
        } = self.arm(&raw.arm, unit)?;
        let armature = self.armature(&raw.arm.armature, &arm)?;
        for (joint, a) in arm.joints.iter_mut().zip(armature) {
            joint.armature = a;
        }
        if raw.angle_unit == AngleUnit::Deg
            && arm
                .joints
                .iter()
                .any(|j| j.kind == crate::model::JointKind::Prismatic)
        {
            return Err(self.error(
                &[Key("angle_unit")],
                "an arm with a prismatic joint takes angle_unit = \"rad\" (its slides are in m, m/s, ...)".into(),
            ));
        }
        let n = arm.num_joints();
        let (raw_points, trajectory): (&[Vec<f64>], _) = match (&raw.path, &raw.trajectory) {
            (Some(path), None) => (&path.points, None),
            (None, Some(t)) => {
                if raw.plan.is_some() {
                    return Err(self.error(
                        &[Key("plan")],
                        "[plan] settings are for planning a [path]; this scenario validates the trajectory in [trajectory], which is not planned".into(),
                    ));
                }
                (&[], Some(self.trajectory_source(t)?))
            }
            (Some(_), Some(_)) => {
                return Err(self.error(
                    &[Key("trajectory")],
                    "give either [path] (via points to plan through) or [trajectory] (a trajectory file to validate), not both".into(),
                ));
            }
            (None, None) => {
                return Err(self.error(
                    &[],
                    "the scenario needs a [path] (via points to plan through) or a [trajectory] (a trajectory file to validate)".into(),
                ));
            }
        };
        if trajectory.is_none() {
            let points = raw_points;
            if !(2..=bounds::MAX_POINTS).contains(&points.len()) {
                return Err(self.error(
                    &[Key("path"), Key("points")],
                    format!(
                        "a path needs from 2 to {} points, got {}",
                        bounds::MAX_POINTS,
                        points.len()
                    ),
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
                let max = bounds::MAX_ANGLE / unit;
                if let Some(j) = p.iter().position(|v| !(v.is_finite() && v.abs() <= max)) {
                    let mut at = at.to_vec();
                    at.push(Index(j));
                    return Err(self.error(
                        &at,
                        format!(
                            "joint {} ({}): expected a finite angle of at most {} {angle} in size, got {}",
                            j + 1,
                            arm.joints[j].name,
                            format::num(max),
                            format::num(p[j])
                        ),
                    ));
                }
            }
        }
        let points: Vec<Vec<f64>> = raw_points
            .iter()
            .map(|p| p.iter().map(|v| v * unit).collect())
            .collect();
        let mut limits = Limits::default();
        for quantity in Quantity::ALL {
            let raw_value = match quantity {
                Quantity::Velocity => &raw.limits.velocity,
                Quantity::Acceleration => &raw.limits.acceleration,
                Quantity::Jerk => &raw.limits.jerk,
                Quantity::Torque => &raw.limits.torque,
            };
            limits[quantity] = self.limit(quantity, raw_value, n, unit, angle)?;
            // The URDF's velocity and effort limits apply where the scenario sets none, if
            // the URDF gives one for every joint.
            let from_urdf: Option<Vec<f64>> = match quantity {
                Quantity::Velocity => urdf_limits.iter().map(|l| l.velocity).collect(),
                Quantity::Torque => urdf_limits.iter().map(|l| l.effort).collect(),
                _ => None,
            };
            if limits[quantity].is_none() && !urdf_limits.is_empty() {
                limits[quantity] = from_urdf;
            }
        }
        let position_limits =
            self.position_limits(&raw.limits.position, &arm, &urdf_limits, unit, angle)?;
        if let Some((k, j, [lo, hi])) = position_limits.iter().enumerate().find_map(|(j, l)| {
            let [lo, hi] = (*l)?;
            let k = points
                .iter()
                .position(|p: &Vec<f64>| !(lo..=hi).contains(&p[j]))?;
            Some((k, j, [lo, hi]))
        }) {
            let scale = if arm.joints[j].kind == crate::model::JointKind::Prismatic {
                1.0
            } else {
                unit
            };
            return Err(self.error(
                &[Key("path"), Key("points"), Index(k), Index(j)],
                format!(
                    "point {} puts joint {} ({}) at {}, outside its position limits [{}, {}]: no timing can reach it",
                    k + 1,
                    j + 1,
                    arm.joints[j].name,
                    format::num(points[k][j] / scale),
                    format::num(lo / scale),
                    format::num(hi / scale)
                ),
            ));
        }
        let plan = raw.plan.unwrap_or_default();
        if trajectory.is_none() {
            plan.validate(raw_points.len())
                .map_err(|e| self.field_error("plan", e))?;
        }
        if arm.planar.is_some() && raw.sim.urdf_dynamics.is_some() {
            return Err(self.error(
                &[Key("sim"), Key("urdf_dynamics")],
                "`urdf_dynamics` is for an arm from a URDF; this arm is given by `links` (its friction is [sim]'s viscous_friction and coulomb_friction)".into(),
            ));
        }
        let mut sim = self.sim(&raw.sim, n, unit)?;
        sim.validate((angle, unit))
            .map_err(|e| self.field_error("sim", e))?;
        // What a Monte Carlo sample varies is `[sim]` as the file gives it.
        let file_sim = sim.clone();
        let mut added_friction = Vec::new();
        // The URDF's joint damping and friction act in the plant, on top of [sim]'s.
        let applied: Vec<String> = arm
            .joints
            .iter()
            .zip(&urdf_dynamics)
            .filter(|(_, d)| d[0] != 0.0 || d[1] != 0.0)
            .map(|(j, [damping, friction])| {
                let (rate, force) = if j.kind == crate::model::JointKind::Prismatic {
                    ("N s/m", "N")
                } else {
                    ("N m s/rad", "N m")
                };
                let mut parts = Vec::new();
                if *damping != 0.0 {
                    parts.push(format!("damping {} {rate}", format::num(*damping)));
                }
                if *friction != 0.0 {
                    parts.push(format!("friction {} {force}", format::num(*friction)));
                }
                format!("{} {}", j.name, parts.join(", "))
            })
            .collect();
        if !applied.is_empty() {
            if raw.sim.urdf_dynamics.unwrap_or(true) {
                for (j, [damping, friction]) in urdf_dynamics.iter().enumerate() {
                    sim.viscous_friction[j] += damping;
                    sim.coulomb_friction[j] += friction;
                }
                added_friction.clone_from(&urdf_dynamics);
                notes.push(format!(
                    "the URDF's joint <dynamics> act in the plant (on top of [sim]'s friction; the controller and planner do not model them, a mismatch; [sim] urdf_dynamics = false leaves them out): {}",
                    applied.join("; ")
                ));
            } else {
                notes.push(format!(
                    "the URDF's joint <dynamics> are left out ([sim] urdf_dynamics = false): {}",
                    applied.join("; ")
                ));
            }
        }
        // A run that cannot be afforded is refused where its length is known already, by what
        // simulates (`plan` does not).
        let mut simulation_refused = None;
        if sim.enabled {
            let settle_steps = sim.settle_time * sim.control_rate;
            if settle_steps > bounds::MAX_CONTROL_STEPS as f64 {
                simulation_refused = Some(self.error(
                    &[Key("sim"), Key("settle_time")],
                    format!(
                        "{} s at {} Hz is more than the {} control steps a run may take",
                        format::num(sim.settle_time),
                        format::num(sim.control_rate),
                        bounds::MAX_CONTROL_STEPS
                    ),
                ));
            } else if let Some(h) = &plan.intervals {
                let total: f64 = h.iter().sum();
                if let Err(why) = crate::simulate::control_steps(&sim, total) {
                    simulation_refused = Some(self.error(&[Key("sim"), Key("control_rate")], why));
                }
            }
        }
        let montecarlo = match &raw.montecarlo {
            None => None,
            Some(m) => {
                if !sim.enabled {
                    return Err(self.error(
                        &[Key("montecarlo")],
                        "a Monte Carlo study runs the closed loop; this scenario has [sim] enabled = false".into(),
                    ));
                }
                let mc = self.montecarlo(m, n, (angle, unit), file_sim, added_friction)?;
                mc.validate()
                    .map_err(|e| self.field_error("montecarlo", e))?;
                Some(mc)
            }
        };
        let names: Vec<String> = arm.joints.iter().map(|j| j.name.clone()).collect();
        let mut checks = self.checks(&raw.checks, unit, &names)?;
        checks.allow_nonzero_velocity_at_trajectory_end = trajectory
            .as_ref()
            .is_some_and(|t: &TrajectorySource| t.allow_nonzero_velocity_at_trajectory_end);
        checks
            .validate((angle, unit))
            .map_err(|e| self.field_error("checks", e))?;
        Ok(Scenario {
            name: raw.name.unwrap_or(stem),
            description: raw.description,
            arm,
            points,
            trajectory,
            limits,
            position_limits,
            plan,
            sim,
            checks,
            montecarlo,
            angle_unit: angle,
            source: self.text.to_string(),
            path: self.path.to_path_buf(),
            visuals,
            locked,
            notes,
            simulation_refused,
        })
    }

    /// The arm, from `links` or `urdf` (exactly one), with the URDF's limits if it has any.
    fn arm(&self, raw: &RawArm, unit: f64) -> Result<LoadedArm, ScenarioError> {
        use Step::Key;
        match (&raw.links, &raw.urdf) {
            (Some(links), None) => {
                for (key, given) in [
                    ("base_link", raw.base_link.is_some()),
                    ("tip_link", raw.tip_link.is_some()),
                    ("packages", raw.packages.is_some()),
                    ("locked", raw.locked.is_some()),
                    ("beyond_tip", raw.beyond_tip.is_some()),
                ] {
                    if given {
                        return Err(self.error(
                            &[Key("arm"), Key(key)],
                            format!(
                                "`{key}` is for a chain of a URDF; this arm is given by `links`"
                            ),
                        ));
                    }
                }
                let gravity = match raw.gravity {
                    None => 0.0,
                    Some(RawGravity::Magnitude(g)) => g,
                    Some(RawGravity::Vector(_)) => {
                        return Err(self.error(
                            &[Key("arm"), Key("gravity")],
                            "a planar arm (`links`) takes gravity as a magnitude along -y; a vector is for URDF arms".into(),
                        ));
                    }
                };
                Ok(LoadedArm {
                    arm: self.planar_arm(links, gravity)?,
                    limits: Vec::new(),
                    visuals: None,
                    dynamics: Vec::new(),
                    locked: Vec::new(),
                    notes: Vec::new(),
                })
            }
            (None, Some(file)) => self.urdf_arm(raw, file, unit),
            (Some(_), Some(_)) => Err(self.error(
                &[Key("arm"), Key("urdf")],
                "give the arm either as `links` or as `urdf`, not both".into(),
            )),
            (None, None) => Err(self.error(
                &[Key("arm")],
                "the arm needs `links` (a planar chain) or `urdf` (a URDF file)".into(),
            )),
        }
    }

    /// The chain of the URDF file `file` (relative to the scenario's folder).
    fn urdf_arm(&self, raw: &RawArm, file: &str, unit: f64) -> Result<LoadedArm, ScenarioError> {
        use Step::Key;
        let here = self.path.parent().unwrap_or(Path::new(""));
        let path = here.join(file);
        let whole = |message: String| ScenarioError {
            file: path.clone(),
            line: 0,
            column: 0,
            field: String::new(),
            message,
        };
        let size = std::fs::metadata(&path)
            .map_err(|e| {
                self.error(
                    &[Key("arm"), Key("urdf")],
                    format!("cannot read the URDF {}: {e}", path.display()),
                )
            })?
            .len();
        if size > bounds::MAX_FILE_BYTES {
            return Err(whole(format!(
                "the URDF is {size} bytes, more than the {} armcheck reads",
                bounds::MAX_FILE_BYTES
            )));
        }
        let bytes =
            std::fs::read(&path).map_err(|e| whole(format!("cannot read the file: {e}")))?;
        let text = String::from_utf8(bytes).map_err(|e| {
            whole(format!(
                "the file is not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ))
        })?;
        let options = urdf::ChainOptions {
            base: raw.base_link.clone(),
            tip: raw.tip_link.clone(),
            locked: raw
                .locked
                .iter()
                .flatten()
                .map(|(k, v)| (k.clone(), *v))
                .collect(),
            angle: unit,
            beyond_tip: raw.beyond_tip.unwrap_or_default(),
        };
        let chain = urdf::chain(&text, &options).map_err(|e| {
            // A `locked` entry the URDF refuses is the scenario's field at fault.
            if e.message.starts_with("`locked`") && e.line == 0 {
                return self.error(&[Key("arm"), Key("locked")], e.message.clone());
            }
            ScenarioError {
                file: path.clone(),
                line: e.line,
                column: usize::from(e.line > 0),
                field: e.element,
                message: e.message,
            }
        })?;
        let mut arm = chain.arm;
        arm.gravity = match raw.gravity {
            None => [0.0, 0.0, -9.81],
            Some(RawGravity::Magnitude(g)) => [0.0, 0.0, -g],
            Some(RawGravity::Vector(g)) => g,
        };
        let g = nalgebra::Vector3::from(arm.gravity);
        if !(g.iter().all(|v| v.is_finite()) && g.norm() <= bounds::MAX_GRAVITY) {
            return Err(self.error(
                &[Key("arm"), Key("gravity")],
                format!(
                    "gravity must be finite and of magnitude at most {} m/s^2",
                    format::num(bounds::MAX_GRAVITY)
                ),
            ));
        }
        self.check_inertia(&arm, &[Key("arm"), Key("urdf")])?;
        let packages: Vec<std::path::PathBuf> = raw
            .packages
            .iter()
            .flatten()
            .map(|p| here.join(p))
            .collect();
        let search = crate::model::package::PackagePath::new(
            packages,
            path.parent().unwrap_or(Path::new("")),
        );
        let names = urdf::ArmVisuals::mesh_names(&chain.visuals, &chain.base_visuals);
        let (meshes, mesh_notes) = search.resolve_all(names.iter().map(String::as_str));
        let mut notes = chain.notes;
        notes.extend(mesh_notes);
        let visuals = urdf::ArmVisuals {
            bodies: chain.visuals,
            base: chain.base_visuals,
            meshes,
        };
        Ok(LoadedArm {
            arm,
            limits: chain.limits,
            visuals: Some(visuals),
            dynamics: chain.dynamics,
            locked: chain.locked,
            notes,
        })
    }

    /// A planar arm: every link within [`crate::bounds`], its centre of mass on the link.
    fn planar_arm(&self, raw_links: &[RawLink], gravity: f64) -> Result<Arm, ScenarioError> {
        use Step::{Index, Key};
        if !(gravity.is_finite() && (0.0..=bounds::MAX_GRAVITY).contains(&gravity)) {
            return Err(self.error(
                &[Key("arm"), Key("gravity")],
                format!(
                    "gravity must be a magnitude from 0 to {} m/s^2 (acting along -y), got {}",
                    format::num(bounds::MAX_GRAVITY),
                    format::num(gravity)
                ),
            ));
        }
        if !(1..=bounds::MAX_JOINTS).contains(&raw_links.len()) {
            return Err(self.error(
                &[Key("arm"), Key("links")],
                format!(
                    "the arm needs from 1 to {} links, got {}",
                    bounds::MAX_JOINTS,
                    raw_links.len()
                ),
            ));
        }
        let mut links = Vec::new();
        for (i, l) in raw_links.iter().enumerate() {
            let at = |f| [Key("arm"), Key("links"), Index(i), Key(f)];
            let [lmin, lmax] = bounds::LINK_LENGTH;
            let checks = [
                (
                    "length",
                    l.length,
                    (lmin..=lmax).contains(&l.length),
                    format!(
                        "a length from {} to {} m",
                        format::num(lmin),
                        format::num(lmax)
                    ),
                ),
                (
                    "mass",
                    l.mass,
                    (0.0..=bounds::MAX_MASS).contains(&l.mass),
                    format!(
                        "a mass >= 0 kg (at most {} kg)",
                        format::num(bounds::MAX_MASS)
                    ),
                ),
                (
                    "com",
                    l.com,
                    l.com.abs() <= l.length,
                    format!(
                        "a distance along the link of at most its length {} m (negative: behind the joint)",
                        format::num(l.length)
                    ),
                ),
                (
                    "inertia",
                    l.inertia,
                    (0.0..=bounds::MAX_INERTIA).contains(&l.inertia),
                    format!(
                        "an inertia >= 0 kg m^2 (at most {} kg m^2)",
                        format::num(bounds::MAX_INERTIA)
                    ),
                ),
            ];
            for (field, value, ok, what) in checks {
                if !(ok && value.is_finite()) {
                    return Err(self.error(
                        &at(field),
                        format!("expected {what}, got {}", format::num(value)),
                    ));
                }
            }
            links.push(Link {
                length: l.length,
                mass: l.mass,
                com: l.com,
                inertia: l.inertia,
            });
        }
        let arm = Arm::planar(links, gravity);
        self.check_inertia(&arm, &[Key("arm"), Key("links")])?;
        Ok(arm)
    }

    /// The chain must have some inertia to move (a massless chain has no dynamics).
    fn check_inertia(&self, arm: &Arm, at: &[Step]) -> Result<(), ScenarioError> {
        let n = arm.num_joints();
        let m = arm.mass_matrix(&vec![0.0; n]);
        // The first joint whose leading block is singular is the one with nothing of its own
        // to move.
        let singular = (1..=n).find(|&k| m.view((0, 0), (k, k)).clone_owned().cholesky().is_none());
        if let Some(k) = singular {
            return Err(self.error(
                at,
                format!(
                    "the arm has no inertia about joint {k} (\"{}\") at its zero position: every mass it moves lies on its axis with no inertia about it, or only moves as the joints before it do; its motion is undefined",
                    arm.joints[k - 1].name
                ),
            ));
        }
        Ok(())
    }

    /// Position limits per joint (SI): the scenario's, else the URDF's; each `lower < upper`,
    /// finite, within [`bounds::MAX_ANGLE`].
    fn position_limits(
        &self,
        raw: &Option<RawPosition>,
        arm: &Arm,
        urdf_limits: &[UrdfLimits],
        unit: f64,
        angle: &str,
    ) -> Result<Vec<Option<[f64; 2]>>, ScenarioError> {
        use Step::{Index, Key};
        let n = arm.num_joints();
        let Some(raw) = raw else {
            let from_urdf: Vec<Option<[f64; 2]>> = urdf_limits.iter().map(|l| l.position).collect();
            return Ok(if from_urdf.iter().any(Option::is_some) {
                from_urdf
            } else {
                Vec::new()
            });
        };
        let at = [Key("limits"), Key("position")];
        let pairs = match raw {
            RawPosition::All(p) => vec![*p; n],
            RawPosition::Each(v) if v.len() == n => v.clone(),
            RawPosition::Each(v) => {
                return Err(self.error(
                    &at,
                    format!(
                        "{} pairs given for {n} joints; give one [lower, upper] per joint or a single pair",
                        v.len()
                    ),
                ));
            }
        };
        let max = bounds::MAX_ANGLE;
        pairs
            .iter()
            .enumerate()
            .map(|(j, &[lo, hi])| {
                let scale = if arm.joints[j].kind == crate::model::JointKind::Prismatic { 1.0 } else { unit };
                let (lo, hi) = (lo * scale, hi * scale);
                if lo.is_finite() && hi.is_finite() && lo < hi && lo.abs() <= max && hi.abs() <= max {
                    Ok(Some([lo, hi]))
                } else {
                    let mut at = at.to_vec();
                    if matches!(raw, RawPosition::Each(_)) {
                        at.push(Index(j));
                    }
                    Err(self.error(
                        &at,
                        format!(
                            "joint {} ({}) position limits must be finite with lower < upper, each of at most {} {angle} in size, got [{}, {}]",
                            j + 1,
                            arm.joints[j].name,
                            format::num(max / scale),
                            format::num(lo / scale),
                            format::num(hi / scale)
                        ),
                    ))
                }
            })
            .collect()
    }

    /// `[arm] armature`: per joint, kg m² (kg for a prismatic joint), from 0 to
    /// [`bounds::MAX_INERTIA`].
    fn armature(&self, value: &Option<PerJoint>, arm: &Arm) -> Result<Vec<f64>, ScenarioError> {
        use Step::{Index, Key};
        let at = [Key("arm"), Key("armature")];
        let values = self.per_joint(&at, value, arm.num_joints(), 0.0, 1.0)?;
        let max = bounds::MAX_INERTIA;
        if let Some(j) = values
            .iter()
            .position(|v| !(v.is_finite() && (0.0..=max).contains(v)))
        {
            let mut at = at.to_vec();
            if matches!(value, Some(PerJoint::Each(_))) {
                at.push(Index(j));
            }
            let unit = if arm.joints[j].kind == crate::model::JointKind::Prismatic {
                "kg"
            } else {
                "kg m^2"
            };
            return Err(self.error(
                &at,
                format!(
                    "joint {} ({}) armature must be from 0 to {} {unit} (a drive's reflected inertia), got {}",
                    j + 1,
                    arm.joints[j].name,
                    format::num(max),
                    format::num(values[j])
                ),
            ));
        }
        Ok(values)
    }

    /// One quantity's limits: a number or one per joint, each in [`bounds::LIMIT_RANGE`] (SI).
    fn limit(
        &self,
        quantity: Quantity,
        value: &Option<PerJoint>,
        n: usize,
        unit: f64,
        angle: &str,
    ) -> Result<Option<Vec<f64>>, ScenarioError> {
        use Step::{Index, Key};
        if value.is_none() {
            return Ok(None);
        }
        let name = quantity.name();
        let at = [Key("limits"), Key(name)];
        let values = self.per_joint(&at, value, n, 0.0, 1.0)?;
        let (scale, unit_name) = match quantity {
            Quantity::Velocity => (unit, format!("{angle}/s")),
            Quantity::Acceleration => (unit, format!("{angle}/s^2")),
            Quantity::Jerk => (unit, format!("{angle}/s^3")),
            Quantity::Torque => (1.0, "N m".to_string()),
        };
        let [lo, hi] = bounds::LIMIT_RANGE;
        let (lo, hi) = (lo / scale, hi / scale);
        if let Some(j) = values
            .iter()
            .position(|v| !(v.is_finite() && (lo..=hi).contains(v)))
        {
            let mut at = at.to_vec();
            if matches!(value, Some(PerJoint::Each(_))) {
                at.push(Index(j));
            }
            return Err(self.error(
                &at,
                format!(
                    "joint {} limit must be > 0 {unit_name} and finite (from {} to {} {unit_name}), got {}",
                    j + 1,
                    format::num(lo),
                    format::num(hi),
                    format::num(values[j])
                ),
            ));
        }
        Ok(Some(values.iter().map(|v| v * scale).collect()))
    }

    /// A per-joint value at `at`: one number for all joints or one per joint, times `scale`
    /// (ranges are checked by the settings' `validate`).
    fn per_joint(
        &self,
        at: &[Step],
        value: &Option<PerJoint>,
        n: usize,
        default: f64,
        scale: f64,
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
        Ok(values.iter().map(|v| v * scale).collect())
    }

    fn sim(&self, raw: &RawSim, n: usize, unit: f64) -> Result<SimSettings, ScenarioError> {
        use Step::Key;
        let d = SimSettings::new(n);
        let at = |f| [Key("sim"), Key(f)];
        Ok(SimSettings {
            enabled: raw.enabled.unwrap_or(d.enabled),
            control_rate: raw.control_rate.unwrap_or(d.control_rate),
            substeps: raw.substeps.unwrap_or(d.substeps),
            natural_frequency: raw.natural_frequency.unwrap_or(d.natural_frequency),
            damping_ratio: raw.damping_ratio.unwrap_or(d.damping_ratio),
            settle_time: raw.settle_time.unwrap_or(d.settle_time),
            mass_scale: self.per_joint(&at("mass_scale"), &raw.mass_scale, n, 1.0, 1.0)?,
            inertia_scale: self.per_joint(&at("inertia_scale"), &raw.inertia_scale, n, 1.0, 1.0)?,
            payload: raw.payload.unwrap_or(d.payload),
            viscous_friction: self.per_joint(
                &at("viscous_friction"),
                &raw.viscous_friction,
                n,
                0.0,
                1.0,
            )?,
            coulomb_friction: self.per_joint(
                &at("coulomb_friction"),
                &raw.coulomb_friction,
                n,
                0.0,
                1.0,
            )?,
            position_noise: raw.position_noise.unwrap_or(0.0) * unit,
            velocity_noise: raw.velocity_noise.unwrap_or(0.0) * unit,
            initial_offset: self.per_joint(
                &at("initial_offset"),
                &raw.initial_offset,
                n,
                0.0,
                unit,
            )?,
            seed: raw.seed.unwrap_or(d.seed),
            delay: raw.delay.unwrap_or(d.delay),
        })
    }

    /// `[montecarlo]`: per knob given, its distributions (one per joint where the knob is per
    /// joint), in the order samples draw them.
    fn montecarlo(
        &self,
        raw: &RawMonteCarlo,
        n: usize,
        angle: (&'static str, f64),
        base: SimSettings,
        added_friction: Vec<[f64; 2]>,
    ) -> Result<MonteCarlo, ScenarioError> {
        use Step::Key;
        let mut knobs = Vec::new();
        for knob in Knob::ALL {
            let given = match knob {
                Knob::MassScale => &raw.mass_scale,
                Knob::InertiaScale => &raw.inertia_scale,
                Knob::Payload => &raw.payload,
                Knob::ViscousFriction => &raw.viscous_friction,
                Knob::CoulombFriction => &raw.coulomb_friction,
                Knob::PositionNoise => &raw.position_noise,
                Knob::VelocityNoise => &raw.velocity_noise,
                Knob::InitialOffset => &raw.initial_offset,
                Knob::Delay => &raw.delay,
            };
            let at = [Key("montecarlo"), Key(knob.name())];
            let each = match (given, knob.per_joint()) {
                (None, _) => continue,
                (Some(RawDistribution::All(d)), true) => vec![*d; n],
                (Some(RawDistribution::All(d)), false) => vec![*d],
                (Some(RawDistribution::Each(v)), true) if v.len() == n => v.clone(),
                (Some(RawDistribution::Each(v)), true) => {
                    return Err(self.error(
                        &at,
                        format!(
                            "{} distributions given for {n} joints; give one per joint or a single one for every joint",
                            v.len()
                        ),
                    ));
                }
                (Some(RawDistribution::Each(_)), false) => {
                    return Err(self.error(
                        &at,
                        format!(
                            "`{}` is one value for the whole arm: give one distribution, not an array",
                            knob.name()
                        ),
                    ));
                }
            };
            knobs.push(KnobDistribution { knob, each });
        }
        let (_, unit) = angle;
        Ok(MonteCarlo {
            samples: raw.samples,
            seed: raw.seed.unwrap_or(0),
            knobs,
            max_failure_rate: raw.max_failure_rate,
            tracking_quantile: raw.tracking_quantile.as_ref().map(|t| TrackingQuantile {
                q: t.q,
                max: t.max * unit,
            }),
            angle,
            base,
            added_friction,
            partition: None,
        })
    }

    /// `[trajectory]`: the file (relative to the scenario's folder) and how to read it.
    fn trajectory_source(&self, raw: &RawTrajectory) -> Result<TrajectorySource, ScenarioError> {
        use Step::Key;
        let at = |k| [Key("trajectory"), Key(k)];
        if raw.file.is_empty() {
            return Err(self.error(&at("file"), "expected the path of a trajectory file".into()));
        }
        let path = self.path.parent().unwrap_or(Path::new("")).join(&raw.file);
        let format = match raw.format.or_else(|| Format::from_path(&path)) {
            Some(f) => f,
            None => {
                return Err(self.error(
                    &at("file"),
                    format!(
                        "cannot tell the format of `{}` from its extension (.yaml, .yml, .csv or .mcap): give [trajectory] format = \"yaml\", \"csv\" or \"mcap\"",
                        raw.file
                    ),
                ));
            }
        };
        if format != Format::Mcap {
            for (key, given) in [
                ("topic", raw.topic.is_some()),
                ("index", raw.index.is_some()),
            ] {
                if given {
                    return Err(self.error(
                        &at(key),
                        format!("`{key}` chooses a message of a rosbag2 MCAP file; this trajectory is {}", format.name()),
                    ));
                }
            }
        }
        Ok(TrajectorySource {
            path,
            format,
            topic: raw.topic.clone(),
            index: raw.index.unwrap_or(0),
            joints: raw.joints.clone(),
            ignore: raw.ignore.clone(),
            allow_nonzero_velocity_at_trajectory_end: raw.allow_nonzero_velocity_at_trajectory_end,
        })
    }

    fn checks(
        &self,
        raw: &RawChecks,
        unit: f64,
        names: &[String],
    ) -> Result<CheckSettings, ScenarioError> {
        use Step::{Index, Key};
        let n = names.len();
        let d = CheckSettings::default();
        let mut expect_failures = Vec::new();
        for (i, name) in raw.expect_failures.iter().flatten().enumerate() {
            let selector = CheckSelector::parse(name, names)
                .map_err(|m| self.error(&[Key("checks"), Key("expect_failures"), Index(i)], m))?;
            expect_failures.push(selector);
        }
        let angle = |v: Option<f64>| v.map(|v| v * unit);
        let tolerance = |key: &'static str, value: &Option<PerJoint>| {
            let at = [Key("checks"), Key(key)];
            let v = self.per_joint(&at, value, n, 0.0, unit)?;
            Ok::<_, ScenarioError>(value.as_ref().map(|_| v))
        };
        Ok(CheckSettings {
            path_tolerance: tolerance("path_tolerance", &raw.path_tolerance)?,
            goal_tolerance: tolerance("goal_tolerance", &raw.goal_tolerance)?,
            goal_time: raw.goal_time.unwrap_or(d.goal_time),
            stopped_velocity_tolerance: angle(raw.stopped_velocity_tolerance)
                .unwrap_or(d.stopped_velocity_tolerance),
            allow_nonzero_velocity_at_trajectory_end: false,
            max_tracking_error: angle(raw.max_tracking_error).unwrap_or(d.max_tracking_error),
            rms_tracking_error: angle(raw.rms_tracking_error),
            final_error: angle(raw.final_error).or(d.final_error),
            allow_saturation: raw.allow_saturation.unwrap_or(d.allow_saturation),
            plan_limits: raw.plan_limits.unwrap_or(d.plan_limits),
            certify: raw.certify.unwrap_or(d.certify),
            expect: raw.expect.unwrap_or(d.expect),
            expect_failures,
        })
    }
}
