//! Random streams: one ChaCha20 stream per source of randomness, keyed by the scenario seed and
//! a fixed per-stream constant, so that switching one source on or off (faults, say) leaves the
//! draws of every other source (the turbulence, the sensor noise) unchanged.

use rand::SeedableRng;
use rand_chacha::ChaCha20Rng;

/// The independent random sources of a simulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// Dryden turbulence grid.
    Turbulence = 1,
    /// Factors that perturb the truth vehicle's derivatives.
    Derivatives = 2,
    /// Slow drift phases of the sustained wind.
    WindDrift = 3,
    /// IMU white noise.
    ImuNoise = 4,
    /// IMU constant biases.
    ImuBias = 5,
    /// Phases of the rotor vibration lines.
    Vibration = 6,
    /// INS noise.
    InsNoise = 7,
    /// Pitot noise.
    AirNoise = 8,
    /// Anemometer noise.
    AnemometerNoise = 9,
    /// The pilot's random stick inputs.
    Pilot = 10,
    /// Rotor-speed sensor noise.
    RotorNoise = 11,
    /// Faults on the IMU topic.
    FaultsImu = 20,
    /// Faults on the INS topic.
    FaultsIns = 21,
    /// Faults on the air topic.
    FaultsAir = 22,
    /// Faults on the controls topic.
    FaultsControls = 23,
}

/// The generator of `stream` for `seed`.
pub fn stream(seed: u64, stream: Stream) -> ChaCha20Rng {
    let mut rng = ChaCha20Rng::seed_from_u64(seed);
    rng.set_stream(stream as u64);
    rng
}
