//! Helpers: complex arithmetic, the analytic transfer functions, sinusoid measurement.

use std::f64::consts::{PI, TAU};

use heliwind_notch_filter::{Coefficients, NotchConfig, NotchFilter};
use heliwind_shared::vehicle::Vehicle;

/// A complex number (kept local so the tests do not use the library's own response code).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct C {
    pub re: f64,
    pub im: f64,
}

impl C {
    pub const ONE: C = C { re: 1.0, im: 0.0 };

    pub fn new(re: f64, im: f64) -> C {
        C { re, im }
    }

    pub fn expj(w: f64) -> C {
        C::new(w.cos(), w.sin())
    }

    pub fn abs(self) -> f64 {
        self.re.hypot(self.im)
    }

    pub fn arg(self) -> f64 {
        self.im.atan2(self.re)
    }

    pub fn db(self) -> f64 {
        20.0 * self.abs().log10()
    }

    pub fn add(self, o: C) -> C {
        C::new(self.re + o.re, self.im + o.im)
    }

    pub fn sub(self, o: C) -> C {
        C::new(self.re - o.re, self.im - o.im)
    }

    pub fn scale(self, k: f64) -> C {
        C::new(self.re * k, self.im * k)
    }

    pub fn mul(self, o: C) -> C {
        C::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }

    pub fn div(self, o: C) -> C {
        let d = o.re * o.re + o.im * o.im;
        C::new(
            (self.re * o.re + self.im * o.im) / d,
            (self.im * o.re - self.re * o.im) / d,
        )
    }
}

/// H(e^{jω}) evaluated from a section's coefficients, ω = 2π f/fs.
pub fn h_from_coefficients(c: &Coefficients, f_hz: f64, fs_hz: f64) -> C {
    let z1 = C::expj(-TAU * f_hz / fs_hz);
    let z2 = z1.mul(z1);
    let num = C::new(c.b0, 0.0).add(z1.scale(c.b1)).add(z2.scale(c.b2));
    let den = C::ONE.add(z1.scale(c.a1)).add(z2.scale(c.a2));
    num.div(den)
}

/// The analog notch H(s) = (s² + g(Ω0/Qa)s + Ω0²)/(s² + (Ω0/Qa)s + Ω0²) through the
/// prewarped bilinear transform s = (1 − z⁻¹)/(1 + z⁻¹), i.e. evaluated at
/// s = jΩ, Ω = tan(π f/fs), with Ω0 = tan(π f0/fs).
///
/// `q` is the digital Q (f0 / −3 dB bandwidth in Hz, scipy's `iirnotch` convention).
/// Prewarping both −3 dB edges of the analog notch (Ω1 Ω2 = Ω0², Ω2 − Ω1 = Ω0/Qa) onto
/// the digital edges gives tan(π BW/fs) = (Ω0/Qa)/(1 + Ω0²), so
/// Qa = Ω0 / ((1 + Ω0²) tan(π f0/(q fs))); Qa → q for f0 ≪ fs.
pub fn analytic_notch(f_hz: f64, fs_hz: f64, f0_hz: f64, q: f64, g: f64) -> C {
    let w = (PI * f_hz / fs_hz).tan();
    let w0 = (PI * f0_hz / fs_hz).tan();
    let qa = w0 / ((1.0 + w0 * w0) * (PI * f0_hz / (q * fs_hz)).tan());
    let s = C::new(0.0, w);
    let s2 = s.mul(s);
    let w02 = C::new(w0 * w0, 0.0);
    let num = s2.add(s.scale(g * w0 / qa)).add(w02);
    let den = s2.add(s.scale(w0 / qa)).add(w02);
    num.div(den)
}

/// The analog 2nd-order Butterworth Ωc²/(s² + √2 Ωc s + Ωc²), prewarped bilinear.
pub fn analytic_lowpass(f_hz: f64, fs_hz: f64, fc_hz: f64) -> C {
    let w = (PI * f_hz / fs_hz).tan();
    let wc = (PI * fc_hz / fs_hz).tan();
    let s = C::new(0.0, w);
    let den = s
        .mul(s)
        .add(s.scale(std::f64::consts::SQRT_2 * wc))
        .add(C::new(wc * wc, 0.0));
    C::new(wc * wc, 0.0).div(den)
}

/// Timestamp (ns) of sample `n` at an exact rate.
pub fn t_ns(n: usize, fs_hz: f64) -> u64 {
    (n as f64 * 1e9 / fs_hz).round() as u64
}

/// Least-squares fit of y[n] = A cos(ωn) + B sin(ωn) + D over `ys` (sample indices
/// `n0..`), returning the complex amplitude A − jB (= H for an input cos(ωn)).
pub fn fit_tone(ys: &[f64], n0: usize, w: f64) -> C {
    // Normal equations of the 3-parameter fit, solved by Cramer's rule.
    let mut m = [[0.0f64; 3]; 3];
    let mut r = [0.0f64; 3];
    for (k, &y) in ys.iter().enumerate() {
        let n = (n0 + k) as f64;
        let phi = [(w * n).cos(), (w * n).sin(), 1.0];
        for i in 0..3 {
            r[i] += phi[i] * y;
            for j in 0..3 {
                m[i][j] += phi[i] * phi[j];
            }
        }
    }
    let det3 = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det3(&m);
    let solve = |col: usize| {
        let mut mc = m;
        for i in 0..3 {
            mc[i][col] = r[i];
        }
        det3(&mc) / d
    };
    C::new(solve(0), -solve(1))
}

/// Feeds cos(2π f n/fs) (plus `offset`) to all six channels of `filter` for
/// `settle + window` samples at the exact rate `fs`, starting at sample `n0`,
/// and returns the measured complex gain of each channel.
pub fn measure_tone(
    filter: &mut NotchFilter,
    f_hz: f64,
    fs_hz: f64,
    n0: usize,
    settle: usize,
    window: usize,
    offset: f64,
) -> [C; 6] {
    let w = TAU * f_hz / fs_hz;
    let mut out: [Vec<f64>; 6] = Default::default();
    for n in n0..n0 + settle + window {
        let x = offset + (w * n as f64).cos();
        let y = filter.process(t_ns(n, fs_hz), [x; 6]);
        if n >= n0 + settle {
            for (o, v) in out.iter_mut().zip(y) {
                o.push(v);
            }
        }
    }
    std::array::from_fn(|i| fit_tone(&out[i], n0 + settle, w))
}

/// Samples for a section to settle: the slowest pole decays by 1e-14 or more.
pub fn settle_samples(filter: &NotchFilter) -> usize {
    let r = filter
        .sections()
        .map(|s| s.coefficients.a2.abs().sqrt())
        .fold(0.0f64, f64::max);
    ((1e-14f64).ln() / r.ln()).ceil() as usize + 100
}

/// The shipped config and the default vehicle's rotor, as the service starts by default.
pub fn shipped_filter() -> NotchFilter {
    let config = NotchConfig::shipped_default().unwrap();
    let vehicle = Vehicle::default_r50().unwrap();
    NotchFilter::new(&config, vehicle.rotor.as_ref()).unwrap()
}

/// A filter from TOML text (no vehicle).
pub fn filter_from(toml: &str) -> NotchFilter {
    let config = NotchConfig::from_toml_str(toml, "test.toml").unwrap();
    NotchFilter::new(&config, None).unwrap()
}
