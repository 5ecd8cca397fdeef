//! A small seeded random source (xoshiro256++ seeded through SplitMix64)
//! with Gaussian samples from the Box-Muller transform, written here so that
//! every target draws the same numbers from the same seed.

/// SplitMix64, used only to expand a seed into xoshiro's 256-bit state.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A reproducible stream of random numbers.
#[derive(Clone, Debug)]
pub struct Rng {
    state: [u64; 4],
    spare_gaussian: Option<f64>,
}

impl Rng {
    /// A stream determined by `seed` and a `stream` number; different stream
    /// numbers give independent sequences, so each sensor has its own and
    /// changing one sensor's rate leaves the others' noise unchanged.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut sm = seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03);
        let state = [splitmix64(&mut sm), splitmix64(&mut sm), splitmix64(&mut sm), splitmix64(&mut sm)];
        Rng { state, spare_gaussian: None }
    }

    /// The next 64 random bits (xoshiro256++).
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.state;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// A uniform sample in the open interval (0, 1): never 0, so its
    /// logarithm is finite.
    pub fn uniform_open(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal sample (mean 0, standard deviation 1).
    pub fn standard_normal(&mut self) -> f64 {
        if let Some(spare) = self.spare_gaussian.take() {
            return spare;
        }
        let radius = libm::sqrt(-2.0 * libm::log(self.uniform_open()));
        let angle = 2.0 * core::f64::consts::PI * self.uniform_open();
        // One argument reduction for both (the same bits as sin and cos).
        let (sin, cos) = libm::sincos(angle);
        self.spare_gaussian = Some(radius * sin);
        radius * cos
    }

    /// A normal sample with the given standard deviation.
    pub fn normal(&mut self, standard_deviation: f64) -> f64 {
        standard_deviation * self.standard_normal()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream() {
        let mut a = Rng::new(42, 1);
        let mut b = Rng::new(42, 1);
        for _ in 0..100 {
            assert_eq!(a.next_u64(), b.next_u64());
        }
        assert_ne!(Rng::new(42, 1).next_u64(), Rng::new(42, 2).next_u64());
        assert_ne!(Rng::new(42, 1).next_u64(), Rng::new(43, 1).next_u64());
    }

    #[test]
    fn normal_has_unit_moments() {
        let mut rng = Rng::new(7, 0);
        let n = 200_000;
        let samples: Vec<f64> = (0..n).map(|_| rng.standard_normal()).collect();
        let mean = samples.iter().sum::<f64>() / n as f64;
        let var = samples.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        let beyond_3_sigma = samples.iter().filter(|x| x.abs() > 3.0).count() as f64 / n as f64;
        assert!((beyond_3_sigma - 0.0027).abs() < 0.0006, "{beyond_3_sigma}");
    }
}
