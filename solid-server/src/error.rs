//! Errors of the solid model (small, exact, with indices).

use config_check::ConfigError;

/// Everything [`crate::SolidModel`] can refuse or detect.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolidError {
    /// Configuration out of range, or a boundary box that selects no particle.
    #[error("{0}")]
    Config(#[from] ConfigError),
    /// An input field has the wrong number of values.
    #[error("field `{field}` has {got} values, expected {expected}")]
    FieldLength {
        /// Field name (`pore_pressure`, `displacement`, `velocity`).
        field: &'static str,
        /// Required length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// An input field holds a NaN or infinity.
    #[error("field `{field}` is not finite at index {index} (value {value})")]
    NonFiniteField {
        /// Field name.
        field: &'static str,
        /// Index of the first offending value.
        index: usize,
        /// The value.
        value: f64,
    },
    /// Non-finite displacement or velocity after a sub-step (time step too large, or a
    /// bad input). The state is left as it was at detection.
    #[error("unstable: non-finite displacement or velocity at particle {particle}, t = {time} s (sub-step {dt} s)")]
    Unstable {
        /// Lowest-index offending particle.
        particle: usize,
        /// End time of the sub-step, s.
        time: f64,
        /// Sub-step size, s.
        dt: f64,
    },
    /// `advance` needs finite times with `t_end >= t_start`.
    #[error("invalid time window [{t_start}, {t_end}] s")]
    InvalidWindow {
        /// Window start, s.
        t_start: f64,
        /// Window end, s.
        t_end: f64,
    },
    /// The window would need more sub-steps than a `u32` counts.
    #[error("window of {window} s needs {required:e} sub-steps of at most {dt_stable} s, more than u32::MAX")]
    TooManySubsteps {
        /// Window length, s.
        window: f64,
        /// Sub-steps required.
        required: f64,
        /// Stable step, s.
        dt_stable: f64,
    },
    /// A quasi-static load step (ADR or Newton) did not reach the tolerance within
    /// `max_iterations`.
    #[error("{solver} did not converge: {iterations} iterations, relative residual {residual:e}; the largest force density left is {worst_force:e} N/m^3 on particle {particle} at ({:e}, {:e}, {:e}) m", position[0], position[1], position[2])]
    NotConverged {
        /// `"ADR"` or `"Newton"`.
        solver: &'static str,
        /// Iterations used.
        iterations: u64,
        /// Relative residual reached.
        residual: f64,
        /// The particle with the largest out-of-balance force density (free dofs only).
        particle: usize,
        /// Its reference position, m (0 beyond the model's dimension).
        position: [f64; 3],
        /// The magnitude of that force density, N/m³ (N/m² per unit depth in 2D).
        worst_force: f64,
    },
    /// An ADR load step still broke bonds after its last relax-and-break round, so the
    /// state is not in equilibrium with its bonds (use smaller load steps).
    #[error("ADR load step: bonds still breaking after {rounds} relax-and-break rounds; use smaller load steps")]
    BreakingDidNotSettle {
        /// Rounds done.
        rounds: usize,
    },
    /// Newton's linear solve failed (the linearised stiffness is not positive definite).
    #[error(transparent)]
    Newton(#[from] crate::newton::NewtonError),
    /// [`crate::SolidModel::restore`]: the bytes are not a snapshot (garbage, truncated,
    /// or trailing bytes).
    #[error("snapshot cannot be decoded: {0}")]
    SnapshotDecode(String),
    /// [`crate::SolidModel::restore`]: a snapshot of another model (an array of the wrong
    /// length).
    #[error("snapshot `{field}` has {got} values, this model needs {expected}")]
    SnapshotMismatch {
        /// [`crate::SolidState`] field.
        field: &'static str,
        /// Length this model needs.
        expected: usize,
        /// Length in the snapshot.
        got: usize,
    },
    /// [`crate::SolidModel::restore`]: a snapshot whose intact masks mark lanes that hold
    /// no bond in this model.
    #[error("snapshot `{field}`: slot {slot} marks absent bonds intact")]
    SnapshotBondMask {
        /// `regular_intact` or `irregular_intact`.
        field: &'static str,
        /// First offending slot.
        slot: usize,
    },
}
