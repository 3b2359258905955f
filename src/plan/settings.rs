//! Planner settings: the `[plan]` table, its defaults and its validation (one place each).

use serde::Deserialize;

use crate::bounds;
use crate::settings::{FieldError, in_range};

/// What the planner minimises.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// Total time T = Σ h_i.
    #[default]
    Time,
}

/// How the timing problem is posed to the SQP.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Formulation {
    /// Dense for paths of up to [`LONG_PATH_POINTS`] points, banded beyond (measured on the
    /// bench's paths: dense is as fast or faster up to about 20 points, and the banded
    /// formulation stalled in a refinement round on one 20-point path; banded is 2x faster at
    /// 30 points and 20-30x at 100).
    #[default]
    Auto,
    /// Over the intervals only, the spline solved inside every evaluation: a dense Jacobian
    /// and a dense BFGS model ([`crate::plan::TimingProblem`]).
    Dense,
    /// Over intervals and knot accelerations, continuity as equalities: sparse Jacobian and
    /// exact block Hessian ([`crate::plan::banded::BandedProblem`]).
    Banded,
}

/// Which solver takes the banded formulation (the dense one always goes to the SQP, whose
/// BFGS model it needs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Solver {
    /// The SQP ([`crate::plan::sqp`]), and the interior-point solver
    /// ([`crate::plan::interior`]) where the SQP stalls (measured: the SQP is faster where it
    /// converges, the interior-point solver converges at degenerate optima where the SQP's
    /// subproblems cannot: `docs/design-planning-at-scale.md`). Once the interior-point
    /// solver has converged a round the SQP stalled in, the start's later rounds go to it
    /// first (the SQP would stall again at the same optimum). Paths of more than 160 points
    /// go to the interior-point solver first from the start, as with [`Solver::Interior`]
    /// (there the SQP's exploration crawls or stalls into the rescue on most paths).
    #[default]
    Auto,
    /// The interior-point solver, the SQP where it stalls.
    Interior,
    /// The SQP only.
    Sqp,
}

/// Planner settings: the `[plan]` table. Defaults in [`PlanSettings::default`], checks in
/// [`PlanSettings::validate`].
#[derive(Clone, Debug, PartialEq, Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlanSettings {
    /// What to minimise (default `"time"`).
    pub objective: Objective,
    /// Smallest allowed interval between knots, s (default 0.01).
    pub min_interval: f64,
    /// Number of starting points of the optimisation; the best converged plan wins (default:
    /// [`DEFAULT_STARTS`] for paths of up to [`LONG_PATH_POINTS`] points, one beyond, see
    /// [`PlanSettings::starts_for`]).
    pub starts: Option<usize>,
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
    /// Wall-clock budget of the whole optimisation (s, default 20): past it, planning ends
    /// `max_iterations` with the diagnosis saying so. Results do not depend on it unless it is
    /// reached.
    pub time_limit: f64,
    /// Print the SQP's iterations to stderr (default false).
    pub trace: bool,
    /// Torque grid per segment on which the refinement rounds look for local maxima, each then
    /// refined (default 128). Not a scenario key: the re-check's certification finds any
    /// maximum between the grid's points and gives it a row, so the grid decides how many
    /// rounds a plan takes, not whether its torque holds (tests coarsen it to show that).
    #[serde(skip)]
    pub refine_samples: usize,
    /// The formulation the SQP solves (default [`Formulation::Auto`]; not a scenario key).
    #[serde(skip)]
    pub formulation: Formulation,
    /// The solver of the banded formulation (default [`Solver::Auto`]; not a scenario key).
    #[serde(skip)]
    pub solver: Solver,
    /// Whether the banded SQP models each moving velocity peak by its exact cone
    /// ([`crate::plan::banded::ConicVelocity`]) rather than by the peak's linearisation
    /// (default false; not a scenario key).
    #[serde(skip)]
    pub velocity_cones: bool,
    /// Whether the SQP solves its dense subproblems by the active-set method
    /// ([`crate::plan::sqp::SqpSettings::active_set`]; default true; not a scenario key: the
    /// benches set it false for Clarabel's figures as the baseline).
    #[serde(skip)]
    pub active_set: bool,
    /// Whether the SQP solves its sparse subproblems (the banded formulation's) by the
    /// condensed interior-point method ([`crate::plan::sqp::SqpSettings::sparse_qp`]; default
    /// true; not a scenario key: the benches set it false for Clarabel's figures).
    #[serde(skip)]
    pub sparse_qp: bool,
}

impl Default for PlanSettings {
    fn default() -> Self {
        Self {
            objective: Objective::Time,
            min_interval: 0.01,
            starts: None,
            seed: 0,
            max_iterations: 200,
            torque_samples: 4,
            intervals: None,
            torque_headroom: 0.0,
            time_limit: 20.0,
            trace: false,
            refine_samples: 128,
            formulation: Formulation::Auto,
            solver: Solver::Auto,
            velocity_cones: false,
            active_set: true,
            sparse_qp: true,
        }
    }
}

/// Starts of a path of up to [`LONG_PATH_POINTS`] points when `starts` is not set.
pub const DEFAULT_STARTS: usize = 4;
/// Paths longer than this (points) are planned from one start when `starts` is not set (on
/// them the bench's starts explore to the same optimum, within 1e-7 relative, and each costs
/// as much as the polish), and in the banded formulation ([`Formulation::Auto`]).
pub const LONG_PATH_POINTS: usize = 30;

impl PlanSettings {
    /// The number of starts for a path of `num_points` points.
    pub fn starts_for(&self, num_points: usize) -> usize {
        self.starts.unwrap_or(if num_points <= LONG_PATH_POINTS {
            DEFAULT_STARTS
        } else {
            1
        })
    }

    /// The formulation for a path of `num_points` points.
    pub fn formulation_for(&self, num_points: usize) -> Formulation {
        match self.formulation {
            Formulation::Auto if num_points > LONG_PATH_POINTS => Formulation::Banded,
            Formulation::Auto => Formulation::Dense,
            f => f,
        }
    }
    /// Checks every field against its range ([`crate::bounds`]); `num_points` via points need
    /// `num_points + 1` fixed intervals.
    pub fn validate(&self, num_points: usize) -> Result<(), FieldError> {
        let [lo, hi] = bounds::INTERVAL_RANGE;
        in_range("min_interval", self.min_interval, lo, hi, "s")?;
        if let Some(starts) = self.starts {
            count("starts", starts, bounds::MAX_STARTS)?;
        }
        count(
            "max_iterations",
            self.max_iterations,
            bounds::MAX_SQP_ITERATIONS,
        )?;
        count(
            "torque_samples",
            self.torque_samples,
            bounds::MAX_TORQUE_SAMPLES,
        )?;
        let [tlo, thi] = bounds::PLAN_TIME_LIMIT;
        in_range("time_limit", self.time_limit, tlo, thi, "s")?;
        if !(self.torque_headroom.is_finite() && (0.0..=0.9).contains(&self.torque_headroom)) {
            return Err(FieldError::new(
                "torque_headroom",
                format!(
                    "expected a fraction from 0 to 0.9 of the torque limit, got {}",
                    crate::format::num(self.torque_headroom)
                ),
            ));
        }
        if let Some(h) = &self.intervals {
            let needed = num_points + 1;
            if h.len() != needed {
                return Err(FieldError::new(
                    "intervals",
                    format!(
                        "{num_points} points need {needed} intervals (two of them to the virtual knots), got {}",
                        h.len()
                    ),
                ));
            }
            for (i, &v) in h.iter().enumerate() {
                in_range("intervals", v, lo, hi, "s").map_err(|e| e.at(i))?;
            }
        }
        Ok(())
    }
}

/// A count from 1 to `max`.
fn count(field: &'static str, value: usize, max: usize) -> Result<(), FieldError> {
    if (1..=max).contains(&value) {
        Ok(())
    } else {
        Err(FieldError::new(
            field,
            format!("expected a whole number from 1 to {max}, got {value}"),
        ))
    }
}
