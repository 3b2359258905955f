//! What armcheck accepts: every count, size and range a scenario may ask for, with its unit.
//!
//! The loader checks each of these before anything runs, so no input can make armcheck
//! allocate without bound, loop without end or overflow its arithmetic (h³ of an interval, the
//! step count of a run). They are generous for real cells (a 1 kHz run of 10 minutes, 2000 via
//! points, 16 joints) and documented in the README; a scenario beyond one is an error naming
//! the field and the bound, exit 2.

/// Largest scenario file read (bytes).
pub const MAX_FILE_BYTES: u64 = 4 << 20;

/// Largest mesh file a URDF visual may name that the recordings read (bytes); a larger one is
/// drawn as a stand-in.
pub const MAX_MESH_BYTES: u64 = 64 << 20;

/// Most joints of an arm.
pub const MAX_JOINTS: usize = 16;

/// Most via points of a path. Memory grows linearly with the path (112 MB at this bound, a
/// 2R path with all four limit kinds), and the planner's time limit bounds the rest: beyond
/// about 300 points a plan needs more than the default 20 s (a generated 2R path of 1000
/// points converged in 97 s), docs/design-planning-at-scale.md.
pub const MAX_POINTS: usize = 2000;

/// Largest |angle| of a via point or an initial offset (rad): about 160 turns.
pub const MAX_ANGLE: f64 = 1e3;

/// Range of a link length (m).
pub const LINK_LENGTH: [f64; 2] = [1e-6, 1e3];

/// Largest link mass and payload (kg).
pub const MAX_MASS: f64 = 1e6;

/// Largest link inertia about its centre of mass (kg m²).
pub const MAX_INERTIA: f64 = 1e9;

/// Largest gravitational acceleration (m/s²).
pub const MAX_GRAVITY: f64 = 1e3;

/// Range of every limit (velocity, acceleration, jerk in rad/s^k, torque in N m), in SI units:
/// smaller limits are below any physical meaning (and denormal ones break the arithmetic).
pub const LIMIT_RANGE: [f64; 2] = [1e-9, 1e12];

/// Range of a fixed interval and of `min_interval` (s). Above it, h³ and the spline system lose
/// all precision; a plan of days is not a robot motion.
pub const INTERVAL_RANGE: [f64; 2] = [1e-6, 1e5];

/// Most starts of the planner.
pub const MAX_STARTS: usize = 64;

/// Most torque sample points per segment in the optimisation.
pub const MAX_TORQUE_SAMPLES: usize = 64;

/// Most SQP iterations per start and refinement round.
pub const MAX_SQP_ITERATIONS: usize = 10_000;

/// Range of the planner's wall-time budget (s).
pub const PLAN_TIME_LIMIT: [f64; 2] = [1e-3, 3600.0];

/// Range of the control rate (Hz): at least 10 control steps per second of motion.
pub const CONTROL_RATE: [f64; 2] = [10.0, 1e5];

/// Most Rapier substeps per control step (of the coarsest of the three runs; the finest takes
/// three times as many).
pub const MAX_SUBSTEPS: usize = 32;

/// Most control steps of one run (duration x control rate): ten minutes at 1 kHz. The record
/// holds about 100 bytes per joint and step; the lossless MCAP file about 110 (P3: 9.1 MB for
/// 27 091 steps of 3 joints), so a run at every bound writes about 1 GB.
pub const MAX_CONTROL_STEPS: usize = 600_000;

/// Most plant work of one run: Rapier substeps (the three integrations together, control steps
/// x substeps x 6) times `1 + joints^2 / 8`, which tracks Rapier's measured cost per substep
/// (2.2 us for a 2R, 3 us for a 3R, 21 us for a 12R arm here). About 20 s on one core: 6e6
/// substeps of a 3R arm, 4.7e5 of a 16-joint one.
pub const MAX_PLANT_WORK: f64 = 1.3e7;

/// Largest settle time (s).
pub const MAX_SETTLE_TIME: f64 = 600.0;

/// Largest natural frequency of the error dynamics times the control period (rad): beyond it
/// the sampled control loop is near instability and the figures mean nothing.
pub const MAX_OMEGA_DT: f64 = 0.25;

/// Largest damping ratio of the error dynamics.
pub const MAX_DAMPING_RATIO: f64 = 100.0;

/// Largest mass or inertia scale of the plant.
pub const MAX_SCALE: f64 = 1e3;

/// Largest friction coefficient (N m s/rad) or Coulomb torque (N m).
pub const MAX_FRICTION: f64 = 1e6;

/// Largest standard deviation of the angle noise (rad) and of the velocity noise (rad/s).
pub const MAX_NOISE: [f64; 2] = [1.0, 100.0];

/// Longest sensor-to-actuator latency (control steps): a second at 1 kHz.
pub const MAX_DELAY: usize = 1000;

/// Most Monte Carlo samples of a scenario (each a closed-loop run).
pub const MAX_SAMPLES: usize = 100_000;

/// Most plant work of the samples one machine runs of a Monte Carlo study (the samples of its
/// shard), in [`MAX_PLANT_WORK`]'s units: about 4 minutes on one core, 2 on two (P3's
/// 200-sample study is 7.0e7, P1's 200 samples 4.4e6). A larger study is spread over shards
/// (`run --partition`), so no file makes one machine run for hours.
pub const MAX_STUDY_WORK: f64 = 1e8;

/// Largest tracking bound (rad).
pub const MAX_TRACKING_BOUND: f64 = 1e3;

/// Largest trajectory file read (bytes): a 100 000-point 6-joint CSV with velocities and
/// accelerations is about 35 MiB.
pub const MAX_TRAJECTORY_BYTES: u64 = 128 << 20;

/// Most points in a trajectory file.
pub const MAX_TRAJECTORY_POINTS: usize = 1_000_000;

/// Longest trajectory (s) from its first to its last `time_from_start`.
pub const MAX_TRAJECTORY_TIME: f64 = 1e5;

/// Largest decompressed chunk of a rosbag2 MCAP file read (bytes); rosbag2 and the MCAP
/// writers chunk at 1-4 MiB.
pub const MAX_BAG_CHUNK_BYTES: u64 = 256 << 20;
