//! `[montecarlo]`: a robustness study's samples, seed, checks and distributions (ranges in
//! [`MonteCarlo`](crate::montecarlo::MonteCarlo)).

use std::fmt;

use serde::Deserialize;

use crate::montecarlo::{Distribution, Knob, KnobDistribution, MonteCarlo, TrackingQuantile};
use crate::scenario::ScenarioError;
use crate::simulate::settings::SimSettings;

use super::load::Validator;
use super::locate::Step;

#[derive(Deserialize)]
#[serde(deny_unknown_fields, expecting = "a table of Monte Carlo settings")]
pub(super) struct RawMonteCarlo {
    pub(super) samples: usize,
    pub(super) seed: Option<u64>,
    pub(super) max_failure_rate: Option<f64>,
    pub(super) tracking_quantile: Option<RawQuantile>,
    pub(super) mass_scale: Option<RawDistribution>,
    pub(super) inertia_scale: Option<RawDistribution>,
    pub(super) payload: Option<RawDistribution>,
    pub(super) viscous_friction: Option<RawDistribution>,
    pub(super) coulomb_friction: Option<RawDistribution>,
    pub(super) position_noise: Option<RawDistribution>,
    pub(super) velocity_noise: Option<RawDistribution>,
    pub(super) initial_offset: Option<RawDistribution>,
    pub(super) delay: Option<RawDistribution>,
}

#[derive(Deserialize)]
#[serde(
    deny_unknown_fields,
    expecting = "a table `{ q = 0.99, max = 1e-3 }` (the quantile and its bound)"
)]
pub(super) struct RawQuantile {
    pub(super) q: f64,
    pub(super) max: f64,
}

/// A knob's distribution: one (for every joint of a per-joint knob), or one per joint.
pub(super) enum RawDistribution {
    All(Distribution),
    Each(Vec<Distribution>),
}

/// `{ uniform = [a, b] }`, `{ normal = [mean, sigma] }` or a number (fixed).
pub(super) struct RawDraw(Distribution);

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

impl Validator<'_> {
    /// `[montecarlo]`: per knob given, its distributions (one per joint where the knob is per
    /// joint), in the order samples draw them.
    pub(super) fn montecarlo(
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
}
