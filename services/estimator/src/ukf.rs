//! A generic unscented Kalman filter on fixed-size nalgebra matrices: the engine the wind
//! filter is built on (the paper's Eqs. 25–37).
//!
//! # Notation (the paper's)
//! - `n` (const `N`): state dimension; `X̂` the state estimate, `P` (`P_x`) its covariance.
//! - `S = 2n + 1` (const `S`): number of sigma points `𝒳ᵢ`, stored as the columns of an `n × S`
//!   matrix; `C_x` the Cholesky factor of `P` (Eq. 31).
//! - `W`: the weights; `Wm` for means, `Wc` for covariances (equal in Julier's set).
//! - `Q`: process noise covariance, `R`: measurement noise covariance (Eq. 26).
//! - `M` (const `M`): size of the full measurement vector `Z`; `Ẑ` its prediction, `Z̃ = Z − Ẑ`
//!   the innovation (Eq. 28), `P_z` the innovation covariance, `P_xz` the state–measurement
//!   cross-covariance, `K = P_xz P_z⁻¹` the gain (Eq. 29).
//!
//! # What it implements
//! - Sigma points (Eqs. 30–32): Julier's set with parameter κ, spread `√(n+κ)`,
//!   `W₀ = κ/(n+κ)`, `Wᵢ = 1/(2(n+κ))`; the paper's set is κ = 1 and is the default. The
//!   scaled set (α, β, κ) of van der Merwe is the option: `λ = α²(n+κ) − n`, spread `√(n+λ)`,
//!   `Wm₀ = λ/(n+λ)`, `Wc₀ = Wm₀ + 1 − α² + β`, `Wᵢ = 1/(2(n+λ))`. `Wm` sums to 1 in both.
//!   Both halves of Eq. 30 are centred on `X̂(k|k)` (its lower branch's `k+1|k` is a typo).
//! - Predict (Eqs. 33–35): every point through the process model, weighted mean, `P + Q`;
//!   every covariance is one product of the deviation matrices, `D · diag(Wc) · Dᵀ`.
//! - Update (Eqs. 27–29, 33–34, 36–37), correcting two typos of the paper: `P_z` includes `R`
//!   (Eq. 36 leaves it out) and `P_xz` is built from deviations `𝒳̃ᵢ` (Eq. 37 writes `𝒳ᵢ`).
//!   The gain comes from a Cholesky solve with `P_z`, never an explicit inverse.
//! - Partial measurements: a row mask `[bool; M]` says which rows are fresh. The update uses
//!   the active rows only: their block of `P_z` is gathered and factorised (`L Lᵀ`), and with
//!   `Y = L⁻¹ P_xzᵀ` and `ν = L⁻¹ Z̃` (their rows) the update is `X̂ += Yᵀ ν`, `P −= Yᵀ Y`,
//!   NIS `= |ν|²` — equal to `K = P_xz P_z⁻¹`, `X̂ += K Z̃`, `P −= K P_z Kᵀ` on those rows, without
//!   forming `K`. An inactive row cannot move the state; no allocation is needed.
//! - Angles: configured state and measurement rows are angles. Their means are circular
//!   (`atan2(Σ W sin, Σ W cos)`), their residuals wrapped to (−π, π], and angle states are kept
//!   in (−π, π]; so sigma points near ±π average to ±π, not 0.
//! - χ² gating support: the NIS of any group of rows on its own sub-block, before the update
//!   ([`Innovation::group_nis`]), and χ² quantiles ([`chi2_quantile`]).
//! - Numerical guards: covariances are symmetrised; a failed Cholesky is retried with a small
//!   diagonal jitter ([`guarded_cholesky`]); non-finite results are an `Err`. Every step computes
//!   into temporaries and commits only on success, so an error never leaves NaN in the filter.
//!
//! # Which sigma points predict the measurement
//! [`MeasurementSigmas::Propagated`] (the default, Eq. 33): `𝒵ᵢ = H(𝒳ᵢ(k+1|k))` from the points
//! the last predict propagated, so this step's `Q` reaches `P` but not `P_z` or `P_xz`. This is
//! also what filterpy 1.4.5's `UnscentedKalmanFilter.update` does: it reuses `sigmas_f` from
//! `predict`. [`MeasurementSigmas::Redrawn`]: fresh points drawn from `(X̂(k+1|k), P(k+1|k))`,
//! which include `Q` (mherb/kalman's choice); on a linear model this is exactly the linear
//! Kalman filter. With no predict since the last update or reset, both modes draw from (X̂, P).
//!
//! Nothing here allocates on the heap or panics; everything lives in `SVector`/`SMatrix`.

use std::f64::consts::PI;

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Numerical and configuration failures of the filter.
#[derive(Debug, Error, Clone, Copy, PartialEq)]
pub enum UkfError {
    /// A parameter fails validation (sigma-point set, probability, dimension...).
    #[error("invalid parameter: {0}")]
    InvalidParameter(&'static str),
    /// A covariance that must be positive definite is not, even after the diagonal jitter.
    #[error("{0} is not positive definite, even after adding a diagonal jitter")]
    NotPositiveDefinite(&'static str),
    /// A NaN or infinity appeared in the named quantity.
    #[error("non-finite value in {0}")]
    NonFinite(&'static str),
    /// A row or state index is not below the dimension.
    #[error("index {index} out of range for dimension {dim}")]
    IndexOutOfRange {
        /// The offending index.
        index: usize,
        /// The dimension it must be below.
        dim: usize,
    },
    /// The innovation was computed before the filter state last changed.
    #[error("innovation is stale: the filter changed since it was computed")]
    StaleInnovation,
}

/// The sigma-point set (configuration; validated by [`SigmaPoints::new`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SigmaSet {
    /// Julier's set: spread `√(n+κ)`, `W₀ = κ/(n+κ)`, `Wᵢ = 1/(2(n+κ))`. Needs `n + κ > 0`.
    Julier {
        /// κ, dimensionless; the paper uses 1.
        kappa: f64,
    },
    /// Van der Merwe's scaled set: `λ = α²(n+κ) − n`. Needs `α > 0` and `n + κ > 0`.
    MerweScaled {
        /// α, the spread scale (> 0).
        alpha: f64,
        /// β, prior-distribution term of `Wc₀` (2 is optimal for a Gaussian).
        beta: f64,
        /// κ, secondary scale.
        kappa: f64,
    },
}

impl Default for SigmaSet {
    /// The paper's set (Eqs. 30–32): Julier with κ = 1.
    fn default() -> Self {
        SigmaSet::Julier { kappa: 1.0 }
    }
}

/// Which sigma points the measurement prediction uses (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MeasurementSigmas {
    /// The points propagated by the last predict (Eq. 33; filterpy 1.4.5 does the same).
    #[default]
    Propagated,
    /// Points redrawn from the predicted `(X̂, P)`, which include `Q`.
    Redrawn,
}

/// The number of sigma points for `n` states, `2n + 1`; usable as a const argument:
/// `Ukf<16, { sigma_count(16) }, 13>`.
pub const fn sigma_count(n: usize) -> usize {
    2 * n + 1
}

/// Validated weights and spread of a sigma-point set for `N` states and `S = 2N+1` points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SigmaPoints<const N: usize, const S: usize> {
    spread: f64,
    wm: SVector<f64, S>,
    wc: SVector<f64, S>,
}

impl<const N: usize, const S: usize> SigmaPoints<N, S> {
    /// Computes the weights, rejecting non-finite parameters and a non-positive `n+κ` or `α`.
    /// `S != 2N+1` (or `N = 0`) is a compile-time error:
    /// ```compile_fail
    /// use heliwind_estimator::ukf::{SigmaPoints, SigmaSet};
    /// let _ = SigmaPoints::<3, 6>::new(SigmaSet::default()); // 3 states need 7 points
    /// ```
    pub fn new(set: SigmaSet) -> Result<Self, UkfError> {
        const {
            assert!(
                N > 0 && S == 2 * N + 1,
                "sigma-point count S must equal 2N+1"
            )
        };
        let n = N as f64;
        // `c` is n+κ (Julier) or n+λ (scaled): the squared spread and the weight denominator.
        let (c, wm0, wc0) = match set {
            SigmaSet::Julier { kappa } => {
                if !kappa.is_finite() || n + kappa <= 0.0 {
                    return Err(UkfError::InvalidParameter("Julier: kappa, n+kappa > 0"));
                }
                (n + kappa, kappa / (n + kappa), kappa / (n + kappa))
            }
            SigmaSet::MerweScaled { alpha, beta, kappa } => {
                let finite = alpha.is_finite() && beta.is_finite() && kappa.is_finite();
                if !finite || alpha <= 0.0 || n + kappa <= 0.0 {
                    return Err(UkfError::InvalidParameter("scaled: alpha > 0, n+kappa > 0"));
                }
                let lambda = alpha * alpha * (n + kappa) - n;
                let wm0 = lambda / (n + lambda);
                (n + lambda, wm0, wm0 + 1.0 - alpha * alpha + beta)
            }
        };
        let mut wm = SVector::<f64, S>::repeat(0.5 / c);
        let mut wc = wm;
        wm[0] = wm0;
        wc[0] = wc0;
        let spread = c.sqrt();
        if !(spread.is_finite() && spread > 0.0) {
            return Err(UkfError::InvalidParameter("sigma-point spread not finite"));
        }
        Ok(Self { spread, wm, wc })
    }

    /// Spread `√(n+κ)` or `√(n+λ)`: the points sit at `X̂ ± spread · C_x(i)`.
    pub fn spread(&self) -> f64 {
        self.spread
    }

    /// Mean weights `Wm` (sum to 1).
    pub fn wm(&self) -> &SVector<f64, S> {
        &self.wm
    }

    /// Covariance weights `Wc` (equal to `Wm` for Julier's set).
    pub fn wc(&self) -> &SVector<f64, S> {
        &self.wc
    }

    /// Draws the sigma points of `(x, p)` (Eq. 30) as columns: `x`, then `x + spread·C_x(i)`,
    /// then `x − spread·C_x(i)`, with `C_x` the guarded Cholesky factor of `p`.
    pub fn draw(
        &self,
        x: &SVector<f64, N>,
        p: &SMatrix<f64, N, N>,
    ) -> Result<SMatrix<f64, N, S>, UkfError> {
        self.draw_counted(x, p).map(|(points, _)| points)
    }

    fn draw_counted(
        &self,
        x: &SVector<f64, N>,
        p: &SMatrix<f64, N, N>,
    ) -> Result<(SMatrix<f64, N, S>, bool), UkfError> {
        finite(x, "state X")?;
        let factor = guarded_cholesky(p, "state covariance P")?;
        let mut points = SMatrix::<f64, N, S>::zeros();
        points.set_column(0, x);
        for (i, c) in factor.l.column_iter().enumerate() {
            let d = c * self.spread;
            points.set_column(1 + i, &(x + d));
            points.set_column(1 + N + i, &(x - d));
        }
        Ok((points, factor.jitter > 0.0))
    }
}

/// A Cholesky factor from [`guarded_cholesky`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CholeskyFactor<const K: usize> {
    /// Lower-triangular `L` with `L Lᵀ = (A + Aᵀ)/2 + jitter · I`.
    pub l: SMatrix<f64, K, K>,
    /// The diagonal jitter that had to be added (0 when none was needed).
    pub jitter: f64,
}

/// Relative sizes of the diagonal jitter tried, in turn, when a factorisation fails: small
/// enough not to bias a healthy covariance, big enough to absorb rounding-level indefiniteness.
const JITTER_STEPS: [f64; 4] = [1e-12, 1e-10, 1e-8, 1e-6];

/// Cholesky factor of the symmetrised `a`; if it fails, retried with `ε · max|aᵢᵢ|` added to
/// the diagonal for ε in 1e-12, 1e-10, 1e-8, 1e-6. Non-finite input is `NonFinite`, failure
/// after the last try `NotPositiveDefinite`; `what` names the matrix in the error.
pub fn guarded_cholesky<const K: usize>(
    a: &SMatrix<f64, K, K>,
    what: &'static str,
) -> Result<CholeskyFactor<K>, UkfError> {
    finite(a, what)?;
    let mut l = symmetrised(a);
    let jitter = guarded_leading(&mut l, K, what)?;
    // The factor is the lower triangle; the upper one still holds the matrix.
    l.fill_upper_triangle(0.0, 1);
    Ok(CholeskyFactor { l, jitter })
}

/// The Cholesky factor of the leading `k × k` block of the symmetric `a`, in place in its
/// lower triangle; when it fails, retried with `ε · max|aᵢᵢ|` added to the diagonal for ε in
/// [`JITTER_STEPS`]. Only the leading block is read or written. The one guarded factorisation
/// of the filter (the whole `P` through [`guarded_cholesky`], the active rows of `P_z` in the
/// update); hand-written because the block's size is known only at run time: nalgebra
/// factorises a whole fixed-size matrix, or a dynamic one that allocates.
fn guarded_leading<const K: usize>(
    a: &mut SMatrix<f64, K, K>,
    k: usize,
    what: &'static str,
) -> Result<f64, UkfError> {
    let original = *a;
    if cholesky_leading(a, k) {
        return Ok(0.0);
    }
    let scale = (0..k)
        .map(|i| original[(i, i)].abs())
        .fold(f64::MIN_POSITIVE, f64::max);
    for step in JITTER_STEPS {
        let jitter = step * scale;
        *a = original;
        for i in 0..k {
            a[(i, i)] += jitter;
        }
        if cholesky_leading(a, k) {
            return Ok(jitter);
        }
    }
    Err(UkfError::NotPositiveDefinite(what))
}

/// `b ← L⁻¹ b` on the first `k` rows, `L` the factor of [`cholesky_leading`].
fn forward_substitute<const K: usize, const C: usize>(
    l: &SMatrix<f64, K, K>,
    k: usize,
    b: &mut SMatrix<f64, K, C>,
) {
    for mut col in b.column_iter_mut() {
        for a in 0..k {
            let mut v = col[a];
            for j in 0..a {
                v -= l[(a, j)] * col[j];
            }
            col[a] = v / l[(a, a)];
        }
    }
}

/// Cholesky–Banachiewicz on the leading `k × k` block: false when a pivot is not positive.
fn cholesky_leading<const K: usize>(a: &mut SMatrix<f64, K, K>, k: usize) -> bool {
    for j in 0..k {
        let mut d = a[(j, j)];
        for p in 0..j {
            d -= a[(j, p)] * a[(j, p)];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        for i in j + 1..k {
            let mut v = a[(i, j)];
            for p in 0..j {
                v -= a[(i, p)] * a[(j, p)];
            }
            a[(i, j)] = v / d;
        }
    }
    true
}

fn symmetrised<const K: usize>(a: &SMatrix<f64, K, K>) -> SMatrix<f64, K, K> {
    (a + a.transpose()) * 0.5
}

fn finite<const R: usize, const C: usize>(
    m: &SMatrix<f64, R, C>,
    what: &'static str,
) -> Result<(), UkfError> {
    if m.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(UkfError::NonFinite(what))
    }
}

/// Wraps an angle to (−π, π], rad (the one wrap of heliwind: `heliwind_shared::frames`).
pub use heliwind_shared::frames::wrap_pi as wrap_angle;

/// A `[bool; K]` mask with `true` at the given indices (angle rows, active rows, a group).
pub fn index_mask<const K: usize>(
    indices: impl IntoIterator<Item = usize>,
) -> Result<[bool; K], UkfError> {
    let mut mask = [false; K];
    for index in indices {
        *mask
            .get_mut(index)
            .ok_or(UkfError::IndexOutOfRange { index, dim: K })? = true;
    }
    Ok(mask)
}

/// Weighted mean of the columns of `points` (Eq. 34); rows flagged in `angles` get the
/// circular mean `atan2(Σ W sin, Σ W cos)`, in (−π, π].
pub fn weighted_mean<const K: usize, const S: usize>(
    points: &SMatrix<f64, K, S>,
    wm: &SVector<f64, S>,
    angles: &[bool; K],
) -> SVector<f64, K> {
    let mut mean = points * wm;
    for (r, _) in angles.iter().enumerate().filter(|(_, a)| **a) {
        let row = points.row(r);
        let s: f64 = row.iter().zip(wm.iter()).map(|(v, w)| w * v.sin()).sum();
        let c: f64 = row.iter().zip(wm.iter()).map(|(v, w)| w * v.cos()).sum();
        mean[r] = wrap_angle(s.atan2(c));
    }
    mean
}

/// `a − b`, with rows flagged in `angles` wrapped to (−π, π].
pub fn residual<const K: usize>(
    a: &SVector<f64, K>,
    b: &SVector<f64, K>,
    angles: &[bool; K],
) -> SVector<f64, K> {
    let mut d = a - b;
    for (v, _) in d.iter_mut().zip(angles).filter(|(_, a)| **a) {
        *v = wrap_angle(*v);
    }
    d
}

/// The columns of `points` minus `mean`, rows flagged in `angles` wrapped to (−π, π].
fn deviations<const K: usize, const S: usize>(
    points: &SMatrix<f64, K, S>,
    mean: &SVector<f64, K>,
    angles: &[bool; K],
) -> SMatrix<f64, K, S> {
    let mut d = *points;
    for mut c in d.column_iter_mut() {
        c -= mean;
    }
    for (r, _) in angles.iter().enumerate().filter(|(_, a)| **a) {
        for v in d.row_mut(r).iter_mut() {
            *v = wrap_angle(*v);
        }
    }
    d
}

/// The columns of `d` scaled by the weights `w`: `d · diag(w)`.
fn weighted<const K: usize, const S: usize>(
    d: &SMatrix<f64, K, S>,
    w: &SVector<f64, S>,
) -> SMatrix<f64, K, S> {
    let mut out = *d;
    for (mut c, &wi) in out.column_iter_mut().zip(w.iter()) {
        c *= wi;
    }
    out
}

/// The process model `Φ` of Eq. 25: one state propagated over `dt_s` (without noise).
pub trait ProcessModel<const N: usize> {
    /// What the model needs besides the state (controls, for the helicopter).
    type Input: ?Sized;
    /// `X(k+1) = Φ{X(k), U(k)}` over `dt_s` seconds.
    fn propagate(&self, x: &SVector<f64, N>, input: &Self::Input, dt_s: f64) -> SVector<f64, N>;
}

/// The measurement model `H` of Eq. 25: the full predicted measurement vector of a state.
pub trait MeasurementModel<const N: usize, const M: usize> {
    /// What the model needs besides the state.
    type Input: ?Sized;
    /// `Z = H{X, U}`, all `M` rows (the mask picks the fresh ones at the update).
    fn measure(&self, x: &SVector<f64, N>, input: &Self::Input) -> SVector<f64, M>;
}

/// Filter options (validated by [`Ukf::new`]). Make angle masks with [`index_mask`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UkfConfig<const N: usize, const M: usize> {
    /// Sigma-point set; default the paper's (Julier, κ = 1).
    pub sigma_set: SigmaSet,
    /// Which points predict the measurement; default the paper's (propagated).
    pub measurement_sigmas: MeasurementSigmas,
    /// States that are angles in rad (heliwind: yaw Ψ, index 8).
    pub state_angles: [bool; N],
    /// Measurement rows that are angles in rad (heliwind: Ψ, row 8).
    pub measurement_angles: [bool; M],
}

impl<const N: usize, const M: usize> Default for UkfConfig<N, M> {
    fn default() -> Self {
        Self {
            sigma_set: SigmaSet::default(),
            measurement_sigmas: MeasurementSigmas::default(),
            state_angles: [false; N],
            measurement_angles: [false; M],
        }
    }
}

/// Normalised innovation squared `Z̃ᵀ P_z⁻¹ Z̃` over `dof` rows.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Nis {
    /// The NIS value (χ²-distributed with `dof` degrees of freedom when the filter is right).
    pub value: f64,
    /// Number of rows it covers.
    pub dof: usize,
}

/// The predicted measurement statistics of one update (Eqs. 28, 34, 36, 37), for all `M` rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Innovation<const N: usize, const M: usize> {
    /// Predicted measurement `Ẑ(k+1|k)` (Eq. 34), circular mean on angle rows.
    pub z_pred: SVector<f64, M>,
    /// Innovation `Z̃ = Z − Ẑ` (Eq. 28), wrapped on angle rows; non-finite where `Z` was.
    pub residual: SVector<f64, M>,
    /// Innovation covariance `P_z = Σ Wc Z̃ᵢ Z̃ᵢᵀ + R` (Eq. 36 with its `R`).
    pub p_z: SMatrix<f64, M, M>,
    /// Cross-covariance `P_xz = Σ Wc 𝒳̃ᵢ Z̃ᵢᵀ` (Eq. 37 with deviations).
    pub p_xz: SMatrix<f64, N, M>,
    epoch: u64,
    repaired: bool,
}

impl<const N: usize, const M: usize> Innovation<N, M> {
    /// NIS over the rows `active` flags, on their own sub-block of `P_z` (a Cholesky of the
    /// active rows only); a non-finite innovation on an active row is `NonFinite`.
    pub fn nis(&self, active: &[bool; M]) -> Result<Nis, UkfError> {
        let none = SMatrix::<f64, 0, M>::zeros();
        Ok(match self.active_block(active, &none)? {
            Some(block) => Nis {
                value: block.whitened.norm_squared(),
                dof: block.dof,
            },
            None => Nis::default(),
        })
    }

    /// The active rows of `P_z` gathered into the leading block and factorised (`L Lᵀ`), with
    /// the innovation whitened (`L⁻¹ Z̃`) and `L⁻¹ Aᵀ` for the active columns of `a`. `None`
    /// when no row is active.
    fn active_block<const C: usize>(
        &self,
        active: &[bool; M],
        a: &SMatrix<f64, C, M>,
    ) -> Result<Option<ActiveBlock<M, C>>, UkfError> {
        let mut rows = [0usize; M];
        let mut dof = 0;
        for (i, _) in active.iter().enumerate().filter(|(_, on)| **on) {
            if !self.residual[i].is_finite() {
                return Err(UkfError::NonFinite("measurement Z"));
            }
            rows[dof] = i;
            dof += 1;
        }
        if dof == 0 {
            return Ok(None);
        }
        let rows = &rows[..dof];
        let mut l = SMatrix::<f64, M, M>::zeros();
        let mut whitened = SVector::<f64, M>::zeros();
        let mut solved = SMatrix::<f64, M, C>::zeros();
        for (r, &i) in rows.iter().enumerate() {
            whitened[r] = self.residual[i];
            solved.set_row(r, &a.column(i).transpose());
            for (c, &j) in rows.iter().enumerate() {
                l[(r, c)] = self.p_z[(i, j)];
            }
        }
        let jitter = guarded_leading(&mut l, dof, "innovation covariance P_z")?;
        forward_substitute(&l, dof, &mut whitened);
        forward_substitute(&l, dof, &mut solved);
        Ok(Some(ActiveBlock {
            dof,
            whitened,
            solved,
            jitter,
        }))
    }

    /// NIS of one group of rows on its own sub-block of `P_z` (e.g. attitude `6..9`), for a χ²
    /// gate before the update: compare with [`chi2_quantile`]`(dof, p)` and drop the group
    /// from the mask if it is exceeded.
    pub fn group_nis(&self, rows: impl IntoIterator<Item = usize>) -> Result<Nis, UkfError> {
        self.nis(&index_mask(rows)?)
    }
}

/// The factorised active rows of one update.
struct ActiveBlock<const M: usize, const C: usize> {
    dof: usize,
    /// `L⁻¹ Z̃` on the first `dof` rows.
    whitened: SVector<f64, M>,
    /// `L⁻¹ Aᵀ` on the first `dof` rows.
    solved: SMatrix<f64, M, C>,
    /// The diagonal jitter the factorisation needed.
    jitter: f64,
}

/// The unscented Kalman filter: `N` states, `S = 2N+1` sigma points, `M` measurement rows.
///
/// One step with a χ² gate on a group (here a heading that wraps, observed with its rate):
/// ```
/// use heliwind_estimator::ukf::*;
/// use nalgebra::{Matrix2, Vector2};
/// struct Turn;
/// impl ProcessModel<2> for Turn {
///     type Input = ();
///     fn propagate(&self, x: &Vector2<f64>, _: &(), dt_s: f64) -> Vector2<f64> {
///         Vector2::new(x[0] + dt_s * x[1], x[1])
///     }
/// }
/// struct Compass;
/// impl MeasurementModel<2, 2> for Compass {
///     type Input = ();
///     fn measure(&self, x: &Vector2<f64>, _: &()) -> Vector2<f64> { *x }
/// }
/// let config = UkfConfig { state_angles: index_mask([0])?, measurement_angles: index_mask([0])?,
///                          ..UkfConfig::default() };
/// let (p0, q, r) = (Matrix2::identity() * 0.1, Matrix2::identity() * 1e-4, Matrix2::identity() * 1e-2);
/// let mut ukf = Ukf::<2, { sigma_count(2) }, 2>::new(&config, Vector2::new(3.1, 0.5), p0, q, r)?;
/// let gate = chi2_quantile(1, 0.9999)?;
/// ukf.predict(&Turn, &(), 0.1)?;
/// let innovation = ukf.innovation(&Compass, &(), &Vector2::new(-3.1, 0.5))?;
/// let mut active = [true, true];
/// active[0] = innovation.group_nis([0])?.value <= gate;
/// let nis = ukf.update_with(&innovation, &active)?;
/// assert!(nis.dof == 2 && ukf.x()[0].abs() > 3.0);
/// # Ok::<(), UkfError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Ukf<const N: usize, const S: usize, const M: usize> {
    points: SigmaPoints<N, S>,
    mode: MeasurementSigmas,
    state_angles: [bool; N],
    measurement_angles: [bool; M],
    x: SVector<f64, N>,
    p: SMatrix<f64, N, N>,
    q: SMatrix<f64, N, N>,
    r: SMatrix<f64, M, M>,
    /// `𝒳ᵢ(k+1|k)` of the last predict, while the estimate is still that prediction.
    propagated: Option<SMatrix<f64, N, S>>,
    /// Bumped by every change of state or noise, to detect a stale [`Innovation`].
    epoch: u64,
    repairs: u64,
}

impl<const N: usize, const S: usize, const M: usize> Ukf<N, S, M> {
    /// Builds a filter at `(x0, p0)` with noises `q`, `r`; checks the sigma set and that
    /// `p0` factorises and `q`, `r` are finite with a non-negative diagonal.
    pub fn new(
        config: &UkfConfig<N, M>,
        x0: SVector<f64, N>,
        p0: SMatrix<f64, N, N>,
        q: SMatrix<f64, N, N>,
        r: SMatrix<f64, M, M>,
    ) -> Result<Self, UkfError> {
        let mut ukf = Self {
            points: SigmaPoints::new(config.sigma_set)?,
            mode: config.measurement_sigmas,
            state_angles: config.state_angles,
            measurement_angles: config.measurement_angles,
            x: SVector::zeros(),
            p: SMatrix::identity(),
            q: SMatrix::zeros(),
            r: SMatrix::identity(),
            propagated: None,
            epoch: 0,
            repairs: 0,
        };
        ukf.set_q(q)?;
        ukf.set_r(r)?;
        ukf.reset(x0, p0)?;
        Ok(ukf)
    }

    /// Restarts at `(x, p)` (angle states wrapped); on `Err` the filter is unchanged.
    pub fn reset(&mut self, x: SVector<f64, N>, p: SMatrix<f64, N, N>) -> Result<(), UkfError> {
        finite(&x, "state X")?;
        guarded_cholesky(&p, "state covariance P")?;
        self.x = self.wrapped_state(x);
        self.p = symmetrised(&p);
        self.propagated = None;
        self.epoch += 1;
        Ok(())
    }

    /// Replaces `Q` (finite, non-negative diagonal; symmetrised).
    pub fn set_q(&mut self, q: SMatrix<f64, N, N>) -> Result<(), UkfError> {
        self.q = checked_noise(&q, "process noise Q")?;
        self.epoch += 1;
        Ok(())
    }

    /// Replaces `Q` by the diagonal matrix of `q` (finite, non-negative): the per-step form,
    /// without scanning a full matrix.
    pub fn set_q_diagonal(&mut self, q: &SVector<f64, N>) -> Result<(), UkfError> {
        if !q.iter().all(|v| v.is_finite()) {
            return Err(UkfError::NonFinite("process noise Q"));
        }
        if q.iter().any(|&v| v < 0.0) {
            return Err(UkfError::InvalidParameter("negative noise variance"));
        }
        self.q = SMatrix::from_diagonal(q);
        self.epoch += 1;
        Ok(())
    }

    /// Replaces `R` (finite, non-negative diagonal; symmetrised).
    pub fn set_r(&mut self, r: SMatrix<f64, M, M>) -> Result<(), UkfError> {
        self.r = checked_noise(&r, "measurement noise R")?;
        self.epoch += 1;
        Ok(())
    }

    /// State estimate `X̂`.
    pub fn x(&self) -> &SVector<f64, N> {
        &self.x
    }

    /// State covariance `P`.
    pub fn p(&self) -> &SMatrix<f64, N, N> {
        &self.p
    }

    /// Process noise `Q`.
    pub fn q(&self) -> &SMatrix<f64, N, N> {
        &self.q
    }

    /// Measurement noise `R`.
    pub fn r(&self) -> &SMatrix<f64, M, M> {
        &self.r
    }

    /// The sigma-point weights in use.
    pub fn sigma_points(&self) -> &SigmaPoints<N, S> {
        &self.points
    }

    /// The propagated points `𝒳ᵢ(k+1|k)` of the last predict, until the next update or reset.
    pub fn propagated_sigmas(&self) -> Option<&SMatrix<f64, N, S>> {
        self.propagated.as_ref()
    }

    /// How many factorisations so far needed the diagonal jitter (a health count).
    pub fn repairs(&self) -> u64 {
        self.repairs
    }

    /// Predict (Eqs. 30–35): draws points from `(X̂, P)`, propagates each over `dt_s`, and
    /// sets `X̂(k+1|k)` to their mean and `P(k+1|k)` to their covariance plus `Q`.
    pub fn predict<F: ProcessModel<N>>(
        &mut self,
        model: &F,
        input: &F::Input,
        dt_s: f64,
    ) -> Result<(), UkfError> {
        if !dt_s.is_finite() {
            return Err(UkfError::NonFinite("time step dt"));
        }
        let (chi, repaired) = self.points.draw_counted(&self.x, &self.p)?;
        let mut prop = SMatrix::<f64, N, S>::zeros();
        for (i, c) in chi.column_iter().enumerate() {
            prop.set_column(i, &model.propagate(&c.into_owned(), input, dt_s));
        }
        finite(&prop, "process model output")?;
        let x = weighted_mean(&prop, &self.points.wm, &self.state_angles);
        let dev = deviations(&prop, &x, &self.state_angles);
        let p = symmetrised(&(self.q + weighted(&dev, &self.points.wc) * dev.transpose()));
        finite(&p, "predicted covariance P")?;
        self.x = x;
        self.p = p;
        self.propagated = Some(prop);
        self.epoch += 1;
        self.repairs += u64::from(repaired);
        Ok(())
    }

    /// The measurement prediction for `z` (all rows), to gate on before [`Ukf::update_with`].
    /// `z` may hold anything (even NaN) on rows that will be inactive.
    pub fn innovation<H: MeasurementModel<N, M>>(
        &self,
        model: &H,
        input: &H::Input,
        z: &SVector<f64, M>,
    ) -> Result<Innovation<N, M>, UkfError> {
        let drawn;
        let (chi, repaired) = match (self.mode, &self.propagated) {
            (MeasurementSigmas::Propagated, Some(prop)) => (prop, false),
            _ => {
                let (points, repaired) = self.points.draw_counted(&self.x, &self.p)?;
                drawn = points;
                (&drawn, repaired)
            }
        };
        let mut zs = SMatrix::<f64, M, S>::zeros();
        for (i, c) in chi.column_iter().enumerate() {
            zs.set_column(i, &model.measure(&c.into_owned(), input));
        }
        finite(&zs, "measurement model output")?;
        let z_pred = weighted_mean(&zs, &self.points.wm, &self.measurement_angles);
        let dz = deviations(&zs, &z_pred, &self.measurement_angles);
        let dzw = weighted(&dz, &self.points.wc);
        let p_z = symmetrised(&(self.r + dzw * dz.transpose()));
        let p_xz = deviations(chi, &self.x, &self.state_angles) * dzw.transpose();
        finite(&p_z, "innovation covariance P_z")?;
        finite(&p_xz, "cross-covariance P_xz")?;
        Ok(Innovation {
            z_pred,
            residual: residual(z, &z_pred, &self.measurement_angles),
            p_z,
            p_xz,
            epoch: self.epoch,
            repaired,
        })
    }

    /// Update (Eqs. 27–29) with the rows `active` flags: `K = P_xz P_z⁻¹` by a Cholesky solve,
    /// `X̂ += K Z̃`, `P −= K P_z Kᵀ` (symmetrised; computed on the active rows without forming `K`, as the module says). Returns the NIS over the active rows; with
    /// none active nothing changes. On `Err` the filter is unchanged.
    pub fn update_with(
        &mut self,
        innovation: &Innovation<N, M>,
        active: &[bool; M],
    ) -> Result<Nis, UkfError> {
        if innovation.epoch != self.epoch {
            return Err(UkfError::StaleInnovation);
        }
        // With L Lᵀ the active block of P_z, Y = L⁻¹ P_xzᵀ (active rows) and ν = L⁻¹ Z̃:
        // K Z̃ = Yᵀ ν, K P_z Kᵀ = Yᵀ Y and NIS = |ν|² (Eqs. 27–29 without forming K).
        let Some(block) = innovation.active_block(active, &innovation.p_xz)? else {
            return Ok(Nis::default());
        };
        let y = &block.solved;
        let (nis, dof, jitter) = (block.whitened.norm_squared(), block.dof, block.jitter);
        let x = self.wrapped_state(self.x + y.tr_mul(&block.whitened));
        let p = symmetrised(&(self.p - y.tr_mul(y)));
        finite(&x, "updated state X")?;
        finite(&p, "updated covariance P")?;
        if !nis.is_finite() {
            return Err(UkfError::NonFinite("NIS"));
        }
        self.x = x;
        self.p = p;
        self.propagated = None;
        self.epoch += 1;
        self.repairs += u64::from(innovation.repaired) + u64::from(jitter > 0.0);
        Ok(Nis { value: nis, dof })
    }

    /// [`Ukf::innovation`] then [`Ukf::update_with`], for callers that do not gate.
    pub fn update<H: MeasurementModel<N, M>>(
        &mut self,
        model: &H,
        input: &H::Input,
        z: &SVector<f64, M>,
        active: &[bool; M],
    ) -> Result<Nis, UkfError> {
        let innovation = self.innovation(model, input, z)?;
        self.update_with(&innovation, active)
    }

    fn wrapped_state(&self, mut x: SVector<f64, N>) -> SVector<f64, N> {
        for (v, _) in x.iter_mut().zip(&self.state_angles).filter(|(_, a)| **a) {
            *v = wrap_angle(*v);
        }
        x
    }
}

fn checked_noise<const K: usize>(
    m: &SMatrix<f64, K, K>,
    what: &'static str,
) -> Result<SMatrix<f64, K, K>, UkfError> {
    finite(m, what)?;
    if m.diagonal().iter().any(|&d| d < 0.0) {
        return Err(UkfError::InvalidParameter("negative noise variance"));
    }
    Ok(symmetrised(m))
}

/// The χ² quantile: the `x` with `P(χ²_dof ≤ x) = probability` (e.g. dof 3, 0.9999 → 21.108).
///
/// Exact closed forms of the χ² survival function for integer dof (a finite sum of Poisson
/// terms for even dof; `erfc` plus a finite sum for odd dof), with `erfc` from a Chebyshev fit
/// (Numerical Recipes' `erfcc`, relative error < 1.2e-7), inverted by bisection. Agrees with
/// scipy's `chi2.ppf` to 1e-6 relative for dof 1..=13 (tested). Not for the hot path: compute
/// the gates once at construction.
pub fn chi2_quantile(dof: usize, probability: f64) -> Result<f64, UkfError> {
    if dof == 0 || dof > 1000 {
        return Err(UkfError::InvalidParameter("chi-square dof in 1..=1000"));
    }
    if !(probability > 0.0 && probability < 1.0) {
        return Err(UkfError::InvalidParameter(
            "chi-square probability in (0, 1)",
        ));
    }
    let tail = 1.0 - probability;
    let mut hi = dof as f64 + 10.0;
    while chi2_survival(dof, hi) > tail {
        hi *= 2.0;
        if hi > 1e7 {
            return Err(UkfError::InvalidParameter("chi-square probability ≈ 1"));
        }
    }
    let mut lo = 0.0;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if chi2_survival(dof, mid) > tail {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(0.5 * (lo + hi))
}

/// χ² quantiles at `probability` for dof `1..=K` (entry `i` is dof `i + 1`): a gate table.
pub fn chi2_quantiles<const K: usize>(probability: f64) -> Result<[f64; K], UkfError> {
    let mut table = [0.0; K];
    for (i, q) in table.iter_mut().enumerate() {
        *q = chi2_quantile(i + 1, probability)?;
    }
    Ok(table)
}

/// `P(χ²_dof > x)` for integer dof ≥ 1.
fn chi2_survival(dof: usize, x: f64) -> f64 {
    let h = 0.5 * x;
    if dof.is_multiple_of(2) {
        // e^(−x/2) Σ_{j<dof/2} (x/2)^j / j!
        let (mut sum, mut term) = (0.0, 1.0);
        for j in 1..=dof / 2 {
            sum += term;
            term *= h / j as f64;
        }
        (-h).exp() * sum
    } else {
        // erfc(√(x/2)) + √(2/π) e^(−x/2) Σ_{j=1}^{(dof−1)/2} x^(j−½) / (1·3···(2j−1))
        let (mut sum, mut term) = (0.0, (2.0 * x / PI).sqrt());
        for j in 1..=(dof - 1) / 2 {
            sum += term;
            term *= x / (2 * j + 1) as f64;
        }
        erfc(h.sqrt()) + (-h).exp() * sum
    }
}

#[rustfmt::skip]
const ERFC_CHEBYSHEV: [f64; 10] = [
    -1.265_512_23, 1.000_023_68, 0.374_091_96, 0.096_784_18, -0.186_288_06,
    0.278_868_07, -1.135_203_98, 1.488_515_87, -0.822_152_23, 0.170_872_77,
];

/// Complementary error function, relative error < 1.2e-7 (Numerical Recipes' `erfcc`).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let series = ERFC_CHEBYSHEV.iter().rev().fold(0.0, |acc, c| c + t * acc);
    let ans = t * (-z * z + series).exp();
    if x >= 0.0 { ans } else { 2.0 - ans }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 5 × 5 rank-4 product, pushed `shift` below (or above) semi-definite.
    fn product(shift: f64) -> SMatrix<f64, 5, 5> {
        let b = SMatrix::<f64, 5, 4>::from_fn(|i, j| (1.0 + 0.3 * i as f64 + 0.7 * j as f64).sin());
        b * b.transpose() + SMatrix::identity() * shift
    }

    #[test]
    fn the_leading_block_factor_is_nalgebras_and_touches_nothing_else() {
        let p = product(0.5);
        let mut a = SMatrix::<f64, 8, 8>::repeat(7.0);
        a.fixed_view_mut::<5, 5>(0, 0).copy_from(&p);
        let before = a;
        assert_eq!(guarded_leading(&mut a, 5, "P"), Ok(0.0));
        let l = p.cholesky().expect("positive definite").l();
        for i in 0..8 {
            for j in 0..8 {
                if i < 5 && j <= i {
                    assert!((a[(i, j)] - l[(i, j)]).abs() < 1e-12, "({i}, {j})");
                } else if i >= 5 || j >= 5 {
                    assert_eq!(a[(i, j)], before[(i, j)], "({i}, {j}) outside the block");
                }
            }
        }
        let mut y = SVector::<f64, 8>::from_fn(|i, _| i as f64 + 1.0);
        forward_substitute(&a, 5, &mut y);
        let z = SVector::<f64, 5>::from_fn(|i, _| i as f64 + 1.0);
        let expected = l.solve_lower_triangular(&z).expect("invertible");
        assert!((y.fixed_rows::<5>(0) - expected).amax() < 1e-12);
        assert_eq!(y[5], 6.0);
    }

    #[test]
    fn the_leading_block_is_repaired_like_the_whole_matrix_or_refused() {
        let p = product(-1e-11);
        assert!(
            p.cholesky().is_none(),
            "must fail plain for the test to mean anything"
        );
        let mut a = SMatrix::<f64, 6, 6>::zeros();
        a.fixed_view_mut::<5, 5>(0, 0).copy_from(&p);
        let jitter = guarded_leading(&mut a, 5, "P").expect("repaired");
        assert!(
            jitter > 0.0 && jitter < 1e-6 * p.diagonal().amax(),
            "{jitter}"
        );
        let mut b = SMatrix::<f64, 6, 6>::zeros();
        b.fixed_view_mut::<5, 5>(0, 0).copy_from(&product(-0.1));
        assert_eq!(
            guarded_leading(&mut b, 5, "P"),
            Err(UkfError::NotPositiveDefinite("P"))
        );
    }
}
