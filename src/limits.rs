//! The limited quantities and the one shape that holds something per quantity.
//!
//! Velocity, acceleration, jerk and torque are limited per joint; everything that has one value
//! (or one list) per quantity, the limits, the maxima of a plan, where they are, which joints
//! reach them, is a [`PerQuantity`], indexed by [`Quantity`].

use serde::Serialize;

/// A limited quantity of a joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// Joint velocity (rad/s).
    Velocity,
    /// Joint acceleration (rad/s²).
    Acceleration,
    /// Joint jerk (rad/s³).
    Jerk,
    /// Joint torque (N m).
    Torque,
}

impl Quantity {
    /// Every quantity, in report order.
    pub const ALL: [Quantity; 4] = [
        Quantity::Velocity,
        Quantity::Acceleration,
        Quantity::Jerk,
        Quantity::Torque,
    ];

    /// Name for messages and check names.
    pub fn name(self) -> &'static str {
        match self {
            Quantity::Velocity => "velocity",
            Quantity::Acceleration => "acceleration",
            Quantity::Jerk => "jerk",
            Quantity::Torque => "torque",
        }
    }

    /// SI unit for a joint that slides (`prismatic`) or turns.
    pub fn unit_for(self, prismatic: bool) -> &'static str {
        if !prismatic {
            return self.unit();
        }
        match self {
            Quantity::Velocity => "m/s",
            Quantity::Acceleration => "m/s^2",
            Quantity::Jerk => "m/s^3",
            Quantity::Torque => "N",
        }
    }

    /// SI unit (of a revolute joint).
    pub fn unit(self) -> &'static str {
        match self {
            Quantity::Velocity => "rad/s",
            Quantity::Acceleration => "rad/s^2",
            Quantity::Jerk => "rad/s^3",
            Quantity::Torque => "N m",
        }
    }
}

/// One `T` per limited quantity.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PerQuantity<T> {
    /// Velocity.
    pub velocity: T,
    /// Acceleration.
    pub acceleration: T,
    /// Jerk.
    pub jerk: T,
    /// Torque.
    pub torque: T,
}

impl<T> PerQuantity<T> {
    /// Builds one from a function of the quantity.
    pub fn from_fn(mut f: impl FnMut(Quantity) -> T) -> Self {
        Self {
            velocity: f(Quantity::Velocity),
            acceleration: f(Quantity::Acceleration),
            jerk: f(Quantity::Jerk),
            torque: f(Quantity::Torque),
        }
    }

    /// Applies `f` to every entry.
    pub fn map<U>(&self, mut f: impl FnMut(Quantity, &T) -> U) -> PerQuantity<U> {
        PerQuantity::from_fn(|q| f(q, &self[q]))
    }

    /// (quantity, entry) in report order.
    pub fn iter(&self) -> impl Iterator<Item = (Quantity, &T)> {
        Quantity::ALL.into_iter().map(move |q| (q, &self[q]))
    }
}

impl<T> std::ops::Index<Quantity> for PerQuantity<T> {
    type Output = T;
    fn index(&self, q: Quantity) -> &T {
        match q {
            Quantity::Velocity => &self.velocity,
            Quantity::Acceleration => &self.acceleration,
            Quantity::Jerk => &self.jerk,
            Quantity::Torque => &self.torque,
        }
    }
}

impl<T> std::ops::IndexMut<Quantity> for PerQuantity<T> {
    fn index_mut(&mut self, q: Quantity) -> &mut T {
        match q {
            Quantity::Velocity => &mut self.velocity,
            Quantity::Acceleration => &mut self.acceleration,
            Quantity::Jerk => &mut self.jerk,
            Quantity::Torque => &mut self.torque,
        }
    }
}

/// Per-joint limits on |velocity| (rad/s), |acceleration| (rad/s²), |jerk| (rad/s³) and
/// |torque| (N m); `None` where a quantity is unlimited.
pub type Limits = PerQuantity<Option<Vec<f64>>>;

/// The larger of `a` and `b`, NaN if either is: a maximum that cannot lose a non-finite value.
pub fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}
