//! The filter's own view of itself, from `/estimate/wind`: the normalised innovation squared
//! (NIS, `νᵀ P_z⁻¹ ν` of each update, with `nis_dof` rows) and the status bits of the contract.
//! For a consistent filter NIS/dof averages 1 and 5 % of the updates exceed the χ²(dof) 95 %
//! quantile.

use crate::summary::{FilterSummary, StatusShares};

/// χ²(k) 95 % quantiles for k = 1..=24 (scipy `chi2.ppf(0.95, k)`).
const CHI2_95: [f64; 24] = [
    3.841459, 5.991465, 7.814728, 9.487729, 11.070498, 12.591587, 14.067140, 15.507313, 16.918978,
    18.307038, 19.675138, 21.026070, 22.362032, 23.684791, 24.995790, 26.296228, 27.587112,
    28.869299, 30.143527, 31.410433, 32.670573, 33.924438, 35.172462, 36.415029,
];

/// Width of the bins of the plotted NIS and status curves, s (wider for logs of more than
/// [`MAX_BINS`] seconds).
pub const BIN_S: f64 = 1.0;

/// Most bins of the curves.
pub const MAX_BINS: usize = 20_000;

/// Status bit names, in bit order (1, 2, 4, 8, 16, 32).
pub const STATUS_NAMES: [&str; 6] = [
    "converged",
    "pitot fused",
    "INS fused",
    "input rejected",
    "(re)initialised",
    "control stale",
];

/// One filter step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// Instant, s.
    pub t_s: f64,
    /// NIS of its update.
    pub nis: f64,
    /// Rows fused.
    pub dof: u32,
    /// Status bits.
    pub status: u32,
}

/// NIS and status over time, in bins of [`BIN_S`].
#[derive(Debug, Clone, Default)]
pub struct FilterCurves {
    /// Bin centres, s.
    pub t_s: Vec<f64>,
    /// Σ NIS / Σ dof per bin (NaN for a bin without updates).
    pub nis_per_dof: Vec<f64>,
    /// Share of the bin's steps with each status bit, 0..1.
    pub status: [Vec<f64>; 6],
}

/// The χ²(k) 95 % quantile (table to 24, Wilson–Hilferty beyond).
pub fn chi2_95(k: u32) -> f64 {
    match k {
        0 => 0.0,
        1..=24 => CHI2_95[(k - 1) as usize],
        _ => {
            let k = f64::from(k);
            let z = 1.644_853_626_951_472_2;
            let a = 2.0 / (9.0 * k);
            k * (1.0 - a + z * a.sqrt()).powi(3)
        }
    }
}

/// The filter summary and its curves.
pub fn summarise(steps: &[Step]) -> (FilterSummary, FilterCurves) {
    let mut updates = 0usize;
    let (mut nis_sum, mut dof_sum, mut above) = (0.0, 0.0, 0usize);
    let mut bits = [0usize; 6];
    let mut first_converged = None;
    let (mut after, mut after_conv) = (0usize, 0usize);
    for s in steps {
        for (b, count) in bits.iter_mut().enumerate() {
            if s.status & (1 << b) != 0 {
                *count += 1;
            }
        }
        let converged = s.status & 1 != 0;
        if converged && first_converged.is_none() {
            first_converged = Some(s.t_s);
        }
        if first_converged.is_some() {
            after += 1;
            after_conv += usize::from(converged);
        }
        if s.dof > 0 && s.nis.is_finite() {
            updates += 1;
            nis_sum += s.nis;
            dof_sum += f64::from(s.dof);
            if s.nis > chi2_95(s.dof) {
                above += 1;
            }
        }
    }
    let share = |c: usize| {
        if steps.is_empty() {
            0.0
        } else {
            c as f64 / steps.len() as f64
        }
    };
    let per_update = |v: f64| {
        if updates > 0 {
            v / updates as f64
        } else {
            f64::NAN
        }
    };
    let summary = FilterSummary {
        steps: steps.len(),
        updates,
        nis_mean: per_update(nis_sum),
        nis_dof_mean: per_update(dof_sum),
        nis_per_dof: if dof_sum > 0.0 {
            nis_sum / dof_sum
        } else {
            f64::NAN
        },
        share_above_chi2_95: per_update(above as f64),
        status: StatusShares {
            converged: share(bits[0]),
            pitot_fused: share(bits[1]),
            ins_fused: share(bits[2]),
            input_rejected: share(bits[3]),
            reinitialised: share(bits[4]),
            control_stale: share(bits[5]),
        },
        reinitialisations: bits[4],
        rejections: bits[3],
        first_converged_s: first_converged,
        converged_share_after_first: (after > 0).then(|| after_conv as f64 / after as f64),
    };
    (summary, curves(steps))
}

fn curves(steps: &[Step]) -> FilterCurves {
    let mut out = FilterCurves::default();
    let (Some(first), Some(last)) = (
        steps.iter().map(|s| s.t_s).min_by(f64::total_cmp),
        steps.iter().map(|s| s.t_s).max_by(f64::total_cmp),
    ) else {
        return out;
    };
    let bin_s = BIN_S.max((last - first) / MAX_BINS as f64);
    // Truncation is the intent: bins of bin_s from the first step.
    let bins = ((last - first) / bin_s).floor() as usize + 1;
    let mut nis = vec![0.0; bins];
    let mut dof = vec![0.0; bins];
    let mut count = vec![0usize; bins];
    let mut bit_count = vec![[0usize; 6]; bins];
    for s in steps {
        let b = (((s.t_s - first) / bin_s).floor() as usize).min(bins - 1);
        count[b] += 1;
        if s.dof > 0 && s.nis.is_finite() {
            nis[b] += s.nis;
            dof[b] += f64::from(s.dof);
        }
        for (i, c) in bit_count[b].iter_mut().enumerate() {
            if s.status & (1 << i) != 0 {
                *c += 1;
            }
        }
    }
    for b in 0..bins {
        if count[b] == 0 {
            continue;
        }
        out.t_s.push(first + (b as f64 + 0.5) * bin_s);
        out.nis_per_dof.push(if dof[b] > 0.0 {
            nis[b] / dof[b]
        } else {
            f64::NAN
        });
        for (series, bits) in out.status.iter_mut().zip(bit_count[b]) {
            series.push(bits as f64 / count[b] as f64);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_hilferty_continues_the_table() {
        // scipy: chi2.ppf(0.95, 25) = 37.652484, (0.95, 40) = 55.758479.
        assert!((chi2_95(25) - 37.652484).abs() < 0.05);
        assert!((chi2_95(40) - 55.758479).abs() < 0.05);
    }

    #[test]
    fn status_shares_count_steps() {
        let steps: Vec<Step> = (0..10)
            .map(|i| Step {
                t_s: i as f64 * 0.1,
                nis: 3.0,
                dof: 3,
                status: if i >= 5 { 1 | 4 } else { 16 },
            })
            .collect();
        let (s, c) = summarise(&steps);
        assert!((s.status.converged - 0.5).abs() < 1e-12);
        assert_eq!(s.reinitialisations, 5);
        assert_eq!(s.first_converged_s, Some(0.5));
        assert!((s.nis_per_dof - 1.0).abs() < 1e-12);
        assert_eq!(c.t_s.len(), 1);
    }
}
