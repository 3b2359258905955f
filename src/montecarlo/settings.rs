//! `[montecarlo]`: how many samples, their seed, the distribution of each realism knob of the
//! plant, and the study's checks; and the draw of one sample's `[sim]` settings.
//!
//! A sample is a function of the seed and its index alone: sample `i` draws from ChaCha8
//! seeded with `seed`, stream `i`, every knob the table names in [`Knob::ALL`]'s order (per
//! joint from the base), then its noise seed. So no sample depends on which others run, on
//! how many threads run them or on the shard they fall in, and `--sample I` replays one.
//!
//! Values are drawn in the file's units (the angle unit for noise and offsets) and turned into
//! SI exactly as the loader turns a `[sim]` value, so a sample's parameters written into
//! `[sim]` give that very run, bit for bit.

use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution as _, StandardNormal};

use crate::bounds;
use crate::format;
use crate::settings::FieldError;
use crate::simulate::SimSettings;

/// A realism knob of the plant that a study may vary.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Knob {
    /// `[sim] mass_scale`, per joint.
    MassScale,
    /// `[sim] inertia_scale`, per joint.
    InertiaScale,
    /// `[sim] payload` (kg).
    Payload,
    /// `[sim] viscous_friction`, per joint (N m s/rad).
    ViscousFriction,
    /// `[sim] coulomb_friction`, per joint (N m).
    CoulombFriction,
    /// `[sim] position_noise` (the file's angle unit).
    PositionNoise,
    /// `[sim] velocity_noise` (the file's angle unit per s).
    VelocityNoise,
    /// `[sim] initial_offset`, per joint (the file's angle unit).
    InitialOffset,
    /// `[sim] delay` (control steps, a whole number).
    Delay,
}

impl Knob {
    /// Every knob, in the order a sample draws them.
    pub const ALL: [Knob; 9] = [
        Knob::MassScale,
        Knob::InertiaScale,
        Knob::Payload,
        Knob::ViscousFriction,
        Knob::CoulombFriction,
        Knob::PositionNoise,
        Knob::VelocityNoise,
        Knob::InitialOffset,
        Knob::Delay,
    ];

    /// Its key, in `[montecarlo]` as in `[sim]`.
    pub fn name(self) -> &'static str {
        match self {
            Knob::MassScale => "mass_scale",
            Knob::InertiaScale => "inertia_scale",
            Knob::Payload => "payload",
            Knob::ViscousFriction => "viscous_friction",
            Knob::CoulombFriction => "coulomb_friction",
            Knob::PositionNoise => "position_noise",
            Knob::VelocityNoise => "velocity_noise",
            Knob::InitialOffset => "initial_offset",
            Knob::Delay => "delay",
        }
    }

    /// Whether it has one value per joint.
    pub fn per_joint(self) -> bool {
        matches!(
            self,
            Knob::MassScale
                | Knob::InertiaScale
                | Knob::ViscousFriction
                | Knob::CoulombFriction
                | Knob::InitialOffset
        )
    }

    /// Whether it is measured in the file's angle unit (its SI value is the file's times the
    /// unit, as the loader computes it).
    fn angular(self) -> bool {
        matches!(
            self,
            Knob::PositionNoise | Knob::VelocityNoise | Knob::InitialOffset
        )
    }

    /// The range `[sim]` accepts for it, in the file's units (`scale` radians per angle unit):
    /// where a normal distribution is truncated.
    pub fn range(self, scale: f64) -> [f64; 2] {
        match self {
            Knob::MassScale => [1e-6, bounds::MAX_SCALE],
            Knob::InertiaScale => [0.0, bounds::MAX_SCALE],
            Knob::Payload => [0.0, bounds::MAX_MASS],
            Knob::ViscousFriction | Knob::CoulombFriction => [0.0, bounds::MAX_FRICTION],
            Knob::PositionNoise => [0.0, bounds::MAX_NOISE[0] / scale],
            Knob::VelocityNoise => [0.0, bounds::MAX_NOISE[1] / scale],
            Knob::InitialOffset => [-bounds::MAX_ANGLE / scale, bounds::MAX_ANGLE / scale],
            Knob::Delay => [0.0, bounds::MAX_DELAY as f64],
        }
    }

    /// Its unit, for people (`angle` the file's angle unit).
    pub fn unit(self, angle: &str) -> String {
        match self {
            Knob::MassScale | Knob::InertiaScale => String::new(),
            Knob::Payload => "kg".into(),
            Knob::ViscousFriction => "N m s/rad".into(),
            Knob::CoulombFriction => "N m".into(),
            Knob::PositionNoise | Knob::InitialOffset => angle.into(),
            Knob::VelocityNoise => format!("{angle}/s"),
            Knob::Delay => "steps".into(),
        }
    }
}

impl serde::Serialize for Knob {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for Knob {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = <String as serde::Deserialize>::deserialize(d)?;
        Knob::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .ok_or_else(|| serde::de::Error::custom(format!("`{name}` is no knob")))
    }
}

/// How a knob's value is drawn (in the file's units).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Distribution {
    /// Always this value.
    Fixed(f64),
    /// Uniform on `[a, b]` (for `delay`, the whole numbers from a to b).
    Uniform([f64; 2]),
    /// Normal with `[mean, sigma]`, truncated to the knob's range (by rejection; for `delay`,
    /// rounded to a whole number).
    Normal([f64; 2]),
}

impl Distribution {
    /// Checks the distribution of `knob` (shown as `field`, joint `joint` where per joint)
    /// against its range.
    fn validate(&self, knob: Knob, scale: f64, angle: &str) -> Result<(), String> {
        let [lo, hi] = knob.range(scale);
        let unit = knob.unit(angle);
        let unit = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        let within = |v: f64| v.is_finite() && (lo..=hi).contains(&v);
        let range = format!("[{}, {}]{unit}", format::num(lo), format::num(hi));
        let whole = |v: f64| knob != Knob::Delay || v.fract() == 0.0;
        match *self {
            Distribution::Fixed(v) => {
                if !within(v) || !whole(v) {
                    return Err(format!(
                        "expected a {} in {range}, got {}",
                        if knob == Knob::Delay {
                            "whole number"
                        } else {
                            "value"
                        },
                        format::num(v)
                    ));
                }
            }
            Distribution::Uniform([a, b]) => {
                if !(within(a) && within(b)) {
                    return Err(format!(
                        "uniform = [{}, {}] reaches outside the range {range} that `{}` accepts",
                        format::num(a),
                        format::num(b),
                        knob.name()
                    ));
                }
                if a > b {
                    return Err(format!(
                        "uniform = [{}, {}] is inverted: give [low, high] with low <= high",
                        format::num(a),
                        format::num(b)
                    ));
                }
                if !(whole(a) && whole(b)) {
                    return Err(format!(
                        "uniform = [{}, {}]: a delay is a whole number of control steps",
                        format::num(a),
                        format::num(b)
                    ));
                }
            }
            Distribution::Normal([mean, sigma]) => {
                if !within(mean) {
                    return Err(format!(
                        "normal = [{}, {}]: the mean must lie in the range {range} the draws are truncated to",
                        format::num(mean),
                        format::num(sigma)
                    ));
                }
                // At most the range's width, so that truncation keeps at least a third of the
                // draws (a mean at the edge and sigma = width keeps P(0 < Z < 1) = 0.34).
                if !(sigma.is_finite() && sigma >= 0.0 && sigma <= hi - lo) {
                    return Err(format!(
                        "normal = [{}, {}]: sigma must be from 0 to the range's width {}{unit}, got {}",
                        format::num(mean),
                        format::num(sigma),
                        format::num(hi - lo),
                        format::num(sigma)
                    ));
                }
            }
        }
        Ok(())
    }

    /// One draw, truncated to `[lo, hi]`.
    fn draw(&self, knob: Knob, [lo, hi]: [f64; 2], rng: &mut ChaCha8Rng) -> f64 {
        match *self {
            Distribution::Fixed(v) => v,
            Distribution::Uniform([a, b]) if knob == Knob::Delay => {
                rng.random_range(a as u64..=b as u64) as f64
            }
            Distribution::Uniform([a, b]) => {
                if a == b {
                    a
                } else {
                    let u: f64 = rng.random();
                    (a + (b - a) * u).clamp(a, b)
                }
            }
            Distribution::Normal([mean, sigma]) => {
                let round = |v: f64| if knob == Knob::Delay { v.round() } else { v };
                if sigma == 0.0 {
                    return round(mean);
                }
                for _ in 0..MAX_REJECTIONS {
                    let z: f64 = StandardNormal.sample(rng);
                    let v = round(mean + sigma * z);
                    if (lo..=hi).contains(&v) {
                        return v;
                    }
                }
                // Never reached in practice (validation keeps a third of the draws); a
                // deterministic end all the same.
                round(mean).clamp(lo, hi)
            }
        }
    }

    /// For people: `uniform [0, 2] kg`.
    pub fn describe(&self, unit: &str) -> String {
        let unit = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        match self {
            Distribution::Fixed(v) => format!("{}{unit}", format::num(*v)),
            Distribution::Uniform([a, b]) => {
                format!("uniform [{}, {}]{unit}", format::num(*a), format::num(*b))
            }
            Distribution::Normal([m, s]) => format!(
                "normal mean {} sigma {}{unit} (truncated)",
                format::num(*m),
                format::num(*s)
            ),
        }
    }
}

/// Draws of a truncated normal before giving up (validation keeps at least a third).
const MAX_REJECTIONS: usize = 10_000;

/// One knob's distributions: one for a scalar knob, one per joint for a per-joint knob.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct KnobDistribution {
    /// The knob.
    pub knob: Knob,
    /// Its distribution, per joint where the knob is per joint.
    pub each: Vec<Distribution>,
}

/// `tracking_quantile = { q = 0.99, max = 1e-3 }`: the q-quantile of every joint's max tracking
/// error over the samples must be at most `max`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackingQuantile {
    /// The quantile, in (0, 1].
    pub q: f64,
    /// Its bound (rad, or m for a slide).
    pub max: f64,
}

/// A study: `[montecarlo]`, with what a sample needs of the scenario's `[sim]`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MonteCarlo {
    /// Samples (each a closed-loop run).
    pub samples: usize,
    /// Seed of the draws.
    pub seed: u64,
    /// The knobs varied, in [`Knob::ALL`]'s order.
    pub knobs: Vec<KnobDistribution>,
    /// The failure rate's 95 % upper confidence bound must be below this.
    pub max_failure_rate: Option<f64>,
    /// A bound on a quantile of the max tracking error.
    pub tracking_quantile: Option<TrackingQuantile>,
    /// The file's angle unit and how many radians one of it is.
    pub angle: (&'static str, f64),
    /// The scenario's `[sim]` as the file gives it (SI), before the URDF's joint dynamics.
    pub base: SimSettings,
    /// Per joint, the URDF's damping and friction the plant adds to `[sim]`'s (empty when none
    /// or `urdf_dynamics = false`).
    pub added_friction: Vec<[f64; 2]>,
    /// The shard of the samples to run (`armcheck run --partition`), or all of them.
    #[serde(skip)]
    pub partition: Option<crate::partition::Partition>,
}

/// What sample `index` drew: each knob's values in the file's units (one per joint where the
/// knob is per joint) and its noise seed.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameters {
    /// Per knob varied, its values.
    pub values: Vec<(Knob, Vec<f64>)>,
    /// `[sim] seed` of the sample.
    pub seed: u64,
}

impl serde::Serialize for Parameters {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = s.serialize_map(Some(self.values.len() + 1))?;
        for (knob, v) in &self.values {
            if knob.per_joint() {
                map.serialize_entry(knob.name(), v)?;
            } else if *knob == Knob::Delay {
                map.serialize_entry(knob.name(), &(v[0] as u64))?;
            } else {
                map.serialize_entry(knob.name(), &v[0])?;
            }
        }
        map.serialize_entry("seed", &self.seed)?;
        map.end()
    }
}

impl Parameters {
    /// As `[sim]` lines (`payload = 1.25`), exact: what written into the scenario replays the
    /// sample.
    pub fn toml_lines(&self) -> Vec<String> {
        let value = |knob: Knob, v: f64| {
            if knob == Knob::Delay {
                format!("{}", v as u64)
            } else {
                format!("{v:?}")
            }
        };
        let mut lines: Vec<String> = self
            .values
            .iter()
            .map(|(knob, v)| {
                if knob.per_joint() {
                    let each: Vec<String> = v.iter().map(|x| value(*knob, *x)).collect();
                    format!("{} = [{}]", knob.name(), each.join(", "))
                } else {
                    format!("{} = {}", knob.name(), value(*knob, v[0]))
                }
            })
            .collect();
        lines.push(format!("seed = {}", self.seed));
        lines
    }
}

impl MonteCarlo {
    /// Checks the counts and every distribution; errors name the field (and joint).
    pub fn validate(&self) -> Result<(), FieldError> {
        if !(1..=bounds::MAX_SAMPLES).contains(&self.samples) {
            return Err(FieldError::new(
                "samples",
                format!(
                    "expected a whole number of samples from 1 to {}, got {}",
                    bounds::MAX_SAMPLES,
                    self.samples
                ),
            ));
        }
        if self.seed > i64::MAX as u64 {
            return Err(FieldError::new(
                "seed",
                format!("expected a seed from 0 to {}", i64::MAX),
            ));
        }
        let (angle, scale) = self.angle;
        for k in &self.knobs {
            for (j, d) in k.each.iter().enumerate() {
                d.validate(k.knob, scale, angle).map_err(|m| {
                    if k.knob.per_joint() && k.each.len() > 1 {
                        FieldError::new(k.knob.name(), format!("joint {}: {m}", j + 1)).at(j)
                    } else {
                        FieldError::new(k.knob.name(), m)
                    }
                })?;
            }
        }
        if let Some(r) = self.max_failure_rate
            && !(r.is_finite() && r > 0.0 && r <= 1.0)
        {
            return Err(FieldError::new(
                "max_failure_rate",
                format!(
                    "expected a fraction of the samples in (0, 1], got {}",
                    format::num(r)
                ),
            ));
        }
        if let Some(t) = self.tracking_quantile {
            if !(t.q.is_finite() && t.q > 0.0 && t.q <= 1.0) {
                return Err(FieldError::new(
                    "tracking_quantile",
                    format!("q: expected a quantile in (0, 1], got {}", format::num(t.q)),
                ));
            }
            let max = bounds::MAX_TRACKING_BOUND;
            if !(t.max.is_finite() && t.max > 0.0 && t.max <= max) {
                return Err(FieldError::new(
                    "tracking_quantile",
                    format!(
                        "max: expected a bound > 0 {angle} (at most {} {angle}), got {}",
                        format::num(max / scale),
                        format::num(t.max / scale)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Sample `index`: what it drew and the `[sim]` settings of its run (SI, the URDF's joint
    /// dynamics added as the loader adds them).
    pub fn draw(&self, index: usize) -> (Parameters, SimSettings) {
        let (_, scale) = self.angle;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(index as u64);
        let mut sim = self.base.clone();
        let mut values = Vec::with_capacity(self.knobs.len());
        for k in &self.knobs {
            let range = k.knob.range(scale);
            let drawn: Vec<f64> = k
                .each
                .iter()
                .map(|d| d.draw(k.knob, range, &mut rng))
                .collect();
            // Into SI exactly as the loader does: angles times the unit, the rest as they are.
            let si = |v: f64| if k.knob.angular() { v * scale } else { v };
            match k.knob {
                Knob::MassScale => sim.mass_scale = drawn.clone(),
                Knob::InertiaScale => sim.inertia_scale = drawn.clone(),
                Knob::Payload => sim.payload = drawn[0],
                Knob::ViscousFriction => sim.viscous_friction = drawn.clone(),
                Knob::CoulombFriction => sim.coulomb_friction = drawn.clone(),
                Knob::PositionNoise => sim.position_noise = si(drawn[0]),
                Knob::VelocityNoise => sim.velocity_noise = si(drawn[0]),
                Knob::InitialOffset => sim.initial_offset = drawn.iter().map(|&v| si(v)).collect(),
                Knob::Delay => sim.delay = drawn[0] as usize,
            }
            values.push((k.knob, drawn));
        }
        // Kept within TOML's integers, so that the seed can be written into `[sim]`.
        sim.seed = rng.next_u64() >> 1;
        for (j, [damping, friction]) in self.added_friction.iter().enumerate() {
            sim.viscous_friction[j] += damping;
            sim.coulomb_friction[j] += friction;
        }
        (
            Parameters {
                values,
                seed: sim.seed,
            },
            sim,
        )
    }
}
