//! Monte Carlo robustness of the tracking verdict: one plan, many seeded closed-loop runs of a
//! plant whose realism knobs (mass and inertia scales, payload, friction, noise, initial
//! offset, latency) are drawn from the distributions `[montecarlo]` gives.
//!
//! Each sample is a function of the study's seed and its index ([`settings`]), runs on one
//! thread with nothing recorded, and is checked as the scenario's own run is; samples run on
//! every core ([`study::run_samples`]). Their results add up to per-joint quantiles, the
//! failure rate with its exact upper confidence bound ([`stats`]), the worst sample and the
//! knob values that fail ([`study::summarise`]), and the study's checks ([`study::checks`]).
//! Shards of the samples (`--partition`) are combined by `armcheck merge` into the report one
//! machine gives: the summary is a function of the samples alone.

pub mod report;
pub mod settings;
pub mod stats;
pub mod study;

pub use settings::{
    Distribution, Knob, KnobDistribution, MonteCarlo, Parameters, TrackingQuantile,
};
pub use study::{Sample, Summary, run_samples, summarise};

use crate::partition::Partition;

/// A study as run: its settings, the shard it is (if any), its samples in index order, their
/// summary and wall time.
#[derive(Clone, Debug)]
pub struct Study {
    /// `[montecarlo]`.
    pub settings: MonteCarlo,
    /// The shard of the samples this run made, or `None` for all of them.
    pub partition: Option<Partition>,
    /// The samples run, in index order.
    pub samples: Vec<Sample>,
    /// Their summary.
    pub summary: Summary,
    /// Why no sample ran (the nominal plan was not simulated), if none did.
    pub why_none: Option<String>,
    /// Wall time of the samples (s): not deterministic.
    pub wall_time_s: f64,
}

impl Study {
    /// The samples of `mc` this run makes: all, or `partition`'s.
    pub fn indices(mc: &MonteCarlo, partition: Option<Partition>) -> Vec<usize> {
        (0..mc.samples)
            .filter(|&i| partition.is_none_or(|p| p.has_sample(i)))
            .collect()
    }

    /// Whether this is one shard of a larger study (its checks wait for `armcheck merge`).
    pub fn is_shard(&self) -> bool {
        self.partition.is_some_and(|p| p.total > 1)
    }
}
