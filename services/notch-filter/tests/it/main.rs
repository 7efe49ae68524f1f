//! Integration tests of the notch filter, one binary (the allocation test has its own).

// clippy.toml allows unwrap in #[test] fns only; the helpers here are test code too.
#![allow(clippy::unwrap_used)]

mod common;

mod bad_config; // each invalid config is rejected, naming the key
mod frequency_response; // coefficients and sinusoids against the analytic notch, 200 frequencies
mod nan_input; // a NaN/Inf resets its channel, is counted, and the filter converges again
mod properties; // proptest: unit DC and Nyquist gain, stable poles, a notch never amplifies
mod rate_change; // jitter is absorbed, a sustained rate change redesigns once, in Hz
mod recommended; // the recommended configuration round-trips through the loader
mod rotor_following; // set_rotor_rpm retunes: bounded, rate-limited
mod scipy_reference; // coefficients and outputs equal scipy's iirnotch/butter + lfilter
mod shipped_config; // 40 dB at the rotor lines, < 0.1 dB in the estimator band, phase lag at 2 Hz
mod stage; // Imu message in, filtered Imu out, sample for sample
mod tracker; // no [rotor]: lines it was never told found and cut 30 dB in 5 s, drift, cross-check
