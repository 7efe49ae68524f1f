//! The lag of the estimate behind the reference. The paper's anemometer stood about five metres
//! upwind of the rotor hub, so every eddy reached it first and the helicopter a distance/speed
//! later (its Fig. 2); comparing without that delay would charge it to the estimator.
//!
//! Method: the along-wind component (along the reference's mean horizontal wind) of both signals
//! on the analysis grid, with a centred 20 s moving mean removed so that the correlation sees
//! the turbulence rather than slow trends; the normalised cross-correlation
//! `r(τ) = Σ a(t)·b(t − τ) / √(Σa² Σb²)` over the pairs where both are valid, for lags up to
//! ±15 s; the best lag refined by a parabola through its neighbours. `τ > 0`: the estimate
//! lags. It is applied (the reference shifted by `+τ`) for the anemometer when `r ≥ 0.3`; for
//! the truth it is only reported, since a lag behind the wind at the CG is the estimator's own.

use crate::series::{Grid, Series};
use crate::summary::{LagEstimate, ReferenceKind};

/// Lags searched: ±this, s.
pub const SEARCH_S: f64 = 15.0;

/// Width of the centred moving mean removed before correlating, s.
pub const DETREND_S: f64 = 20.0;

/// Least correlation for the lag to be applied.
pub const MIN_CORRELATION: f64 = 0.3;

/// The lag of `est` behind `reference`; `None` when they share too little valid time.
pub fn estimate_lag(
    est: &Series<3>,
    reference: &Series<3>,
    grid: &Grid,
    kind: ReferenceKind,
) -> Option<LagEstimate> {
    let mean = reference
        .moments(reference.info().first_s, reference.info().last_s)
        .mean()?;
    let speed = mean[0].hypot(mean[1]);
    let unit = if speed > 0.5 {
        [mean[0] / speed, mean[1] / speed]
    } else {
        // Calm: correlate the horizontal axis that carries the most variance.
        let sd = reference
            .moments(reference.info().first_s, reference.info().last_s)
            .std()?;
        if sd[0] >= sd[1] {
            [1.0, 0.0]
        } else {
            [0.0, 1.0]
        }
    };
    let along = |s: &Series<3>| -> Vec<Option<f64>> {
        grid.times()
            .map(|t| {
                let v = s.cell_mean(t, grid.dt_s)?;
                let m = s.moments(t - 0.5 * DETREND_S, t + 0.5 * DETREND_S).mean()?;
                Some((v[0] - m[0]) * unit[0] + (v[1] - m[1]) * unit[1])
            })
            .collect()
    };
    let a = along(est);
    let b = along(reference);
    let max_lag = ((SEARCH_S / grid.dt_s).round() as usize).min(grid.n / 2);
    if max_lag < 2 {
        return None;
    }
    let corr_at = |j: isize| -> Option<f64> {
        let (mut sab, mut saa, mut sbb, mut n) = (0.0, 0.0, 0.0, 0usize);
        for (k, av) in a.iter().enumerate() {
            let Some(av) = av else { continue };
            let kb = k as isize - j;
            if kb < 0 {
                continue;
            }
            let Some(Some(bv)) = b.get(kb as usize) else {
                continue;
            };
            sab += av * bv;
            saa += av * av;
            sbb += bv * bv;
            n += 1;
        }
        (n >= 20 && saa > 0.0 && sbb > 0.0).then(|| sab / (saa * sbb).sqrt())
    };
    let lags: Vec<isize> = (-(max_lag as isize)..=max_lag as isize).collect();
    let r: Vec<Option<f64>> = lags.iter().map(|&j| corr_at(j)).collect();
    let (best, r_best) = r
        .iter()
        .enumerate()
        .filter_map(|(i, v)| v.map(|v| (i, v)))
        .max_by(|x, y| x.1.total_cmp(&y.1))?;
    let mut offset = 0.0;
    if best > 0
        && let (Some(Some(rm)), Some(Some(rp))) = (r.get(best - 1), r.get(best + 1))
    {
        let denom = rm - 2.0 * r_best + rp;
        if denom < 0.0 {
            offset = (0.5 * (rm - rp) / denom).clamp(-0.5, 0.5);
        }
    }
    let lag_s = (lags[best] as f64 + offset) * grid.dt_s;
    let applied = kind == ReferenceKind::Anemometer && r_best >= MIN_CORRELATION;
    // Two decimals of a tiny negative lag would print as "-0.00".
    let shown = if lag_s.abs() < 0.005 { 0.0 } else { lag_s };
    let note = match (kind, applied) {
        (ReferenceKind::Anemometer, true) => format!(
            "the estimate lags the anemometer by {shown:.2} s (correlation {r_best:.2} of the along-wind component); compared at that lag"
        ),
        (ReferenceKind::Anemometer, false) => format!(
            "the anemometer's lag is unclear (best correlation {r_best:.2} at {shown:.2} s, below {MIN_CORRELATION}); compared without a shift"
        ),
        (ReferenceKind::Truth, _) => format!(
            "the estimate lags the truth by {shown:.2} s (correlation {r_best:.2}); not compensated: it is the estimator's own delay"
        ),
    };
    Some(LagEstimate {
        lag_s,
        correlation: r_best,
        search_s: SEARCH_S,
        applied,
        note,
    })
}
