//! A naive reference: recomputes a window's report from the whole list of
//! observations, directly from the definitions (two-pass, every δWᵢ rotated
//! with its own attitude and the report's W0), with none of the running sums
//! or the z-vector algebra of the library.

use heliwind_shared::frames::{KT_PER_MPS, dcm_ned_to_body, direction_from_deg};
use heliwind_wind_stats::wind::{
    COVERAGE_GAP_NS, MAX_WIND_MPS, Quality, WindObservation, flags, intensity_class,
};

/// The reference report of a window of `window_s` at the time of the last
/// observation. Models everything but ring overflow and clock resets.
#[derive(Clone, Copy, Debug, Default)]
pub struct Reference {
    pub fill: f64,
    pub sustained: [f64; 2],
    pub speed_mps: f64,
    pub speed_kt: f64,
    pub direction_from_deg: f64,
    pub var_body: [f64; 3],
    pub var_wind: [f64; 3],
    pub intensity: u32,
    pub flags: u32,
}

/// (weight inside the window in ns, W, C_I^B) of a used sample.
type Used = (f64, [f64; 3], [[f64; 3]; 3]);

fn valid(o: &WindObservation) -> bool {
    o.wind_ned_mps
        .iter()
        .all(|w| w.is_finite() && w.abs() <= MAX_WIND_MPS)
        && o.euler_rad.iter().all(|a| a.is_finite())
}

pub fn reference(
    obs: &[WindObservation],
    window_s: f64,
    calm_speed_mps: f64,
    clear_on_reinit: bool,
) -> Reference {
    let Some(last) = obs.last() else {
        return Reference::default();
    };
    let now = last.t_ns as i128;
    let span = (window_s * 1e9).round() as i128;
    let start = now - span;

    // Only what follows the latest clear (a re-initialisation with clear_on_reinit).
    let first = if clear_on_reinit {
        obs.iter()
            .rposition(|o| o.quality == Quality::Reinitialised)
            .unwrap_or(0)
    } else {
        0
    };
    let obs = &obs[first..];

    let mut used: Vec<Used> = Vec::new();
    let mut flags = 0;
    for (i, o) in obs.iter().enumerate() {
        let t = o.t_ns as i128;
        let in_window = t > start;
        let usable = valid(o) && o.quality == Quality::Converged;
        if in_window && o.quality == Quality::Converged && !valid(o) {
            flags |= flags::REJECTED;
        }
        if in_window && o.quality != Quality::Converged {
            flags |= flags::EXCLUDED_NOT_CONVERGED;
        }
        if in_window && o.quality == Quality::Reinitialised {
            flags |= flags::REINITIALISED;
        }
        // A clear starts a new coverage: the clearing step has no predecessor.
        let prev = if i == 0 {
            None
        } else {
            Some(obs[i - 1].t_ns as i128)
        };
        let w = match prev {
            Some(p) if t - p <= COVERAGE_GAP_NS as i128 => t - p,
            _ => 0,
        };
        if usable && in_window {
            let inside = t - (t - w).max(start);
            used.push((inside as f64, o.wind_ned_mps, dcm_ned_to_body(o.euler_rad)));
        }
    }
    let history_start = obs[0].t_ns as i128;
    if now - history_start < span {
        flags |= flags::WINDOW_NOT_FULL;
    }
    let covered: f64 = used.iter().map(|u| u.0).sum();
    let fill = (covered / span as f64).clamp(0.0, 1.0);
    if covered <= 0.0 {
        return Reference {
            fill,
            flags: flags | flags::NO_DATA,
            ..Reference::default()
        };
    }
    let mean = |f: &dyn Fn(&Used) -> f64| used.iter().map(|u| u.0 * f(u)).sum::<f64>() / covered;
    let w0 = [mean(&|u| u.1[0]), mean(&|u| u.1[1])];
    let speed = w0[0].hypot(w0[1]);
    let calm = speed < calm_speed_mps || speed == 0.0;
    let along = if calm {
        [1.0, 0.0, 0.0]
    } else {
        [w0[0] / speed, w0[1] / speed, 0.0]
    };
    let across = [-along[1], along[0], 0.0];
    let axes = [along, across, [0.0, 0.0, 1.0]];
    let delta = |u: &Used| [u.1[0] - w0[0], u.1[1] - w0[1], u.1[2]];
    let dot = |a: &[f64; 3], b: &[f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let variance = |f: &dyn Fn(&Used) -> f64| {
        let m = mean(f);
        mean(&|u| (f(u) - m).powi(2))
    };
    let var_body = [0, 1, 2].map(|k| variance(&|u| dot(&u.2[k], &delta(u))));
    let var_wind = [0, 1, 2].map(|k| variance(&|u| dot(&axes[k], &delta(u))));
    if calm {
        flags |= flags::CALM;
    }
    Reference {
        fill,
        sustained: w0,
        speed_mps: speed,
        speed_kt: speed * KT_PER_MPS,
        direction_from_deg: direction_from_deg(w0[0], w0[1]),
        var_body,
        var_wind,
        intensity: intensity_class(var_wind[2].max(0.0).sqrt()),
        flags,
    }
}
