//! Seeded fault injection on the simulated link: byte drops and bit flips.
//!
//! `--fault drop=P,flip=P,seed=N`: each byte crossing the link (either direction) is
//! dropped with probability `drop`, else has one random bit flipped with probability
//! `flip`. The same seed gives the same faults for the same byte stream.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt;
use std::str::FromStr;

/// Fault probabilities and seed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultSpec {
    /// Probability that a byte is dropped, 0..=1.
    pub drop: f64,
    /// Probability that a byte has one bit flipped, 0..=1.
    pub flip: f64,
    /// RNG seed.
    pub seed: u64,
}

impl Default for FaultSpec {
    fn default() -> Self {
        FaultSpec {
            drop: 0.0,
            flip: 0.0,
            seed: 1,
        }
    }
}

/// A `--fault` value that does not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("bad fault spec {spec:?}: {why} (expected drop=P,flip=P,seed=N)")]
pub struct FaultSpecError {
    spec: String,
    why: &'static str,
}

impl FromStr for FaultSpec {
    type Err = FaultSpecError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = |why| FaultSpecError {
            spec: s.to_owned(),
            why,
        };
        let mut spec = FaultSpec::default();
        for part in s.split(',').filter(|p| !p.is_empty()) {
            let (key, value) = part.split_once('=').ok_or_else(|| err("missing '='"))?;
            match key.trim() {
                "drop" | "flip" => {
                    let p: f64 = value.trim().parse().map_err(|_| err("not a number"))?;
                    if !(0.0..=1.0).contains(&p) {
                        return Err(err("probability outside 0..=1"));
                    }
                    if key.trim() == "drop" {
                        spec.drop = p;
                    } else {
                        spec.flip = p;
                    }
                }
                "seed" => {
                    spec.seed = value
                        .trim()
                        .parse()
                        .map_err(|_| err("seed not an integer"))?
                }
                _ => return Err(err("unknown key")),
            }
        }
        Ok(spec)
    }
}

impl fmt::Display for FaultSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "drop={},flip={},seed={}",
            self.drop, self.flip, self.seed
        )
    }
}

/// Applies a [`FaultSpec`] to byte streams.
pub struct FaultInjector {
    spec: FaultSpec,
    rng: ChaCha8Rng,
    /// Bytes dropped so far.
    pub dropped: u64,
    /// Bytes with a flipped bit so far.
    pub flipped: u64,
}

impl FaultInjector {
    /// An injector for `spec`.
    pub fn new(spec: FaultSpec) -> Self {
        FaultInjector {
            spec,
            rng: ChaCha8Rng::seed_from_u64(spec.seed),
            dropped: 0,
            flipped: 0,
        }
    }

    /// Whether any fault is configured.
    pub fn active(&self) -> bool {
        self.spec.drop > 0.0 || self.spec.flip > 0.0
    }

    /// Passes `input` through the faults, appending what survives to `out`.
    pub fn apply(&mut self, input: &[u8], out: &mut Vec<u8>) {
        if !self.active() {
            out.extend_from_slice(input);
            return;
        }
        for &b in input {
            if self.rng.random_bool(self.spec.drop) {
                self.dropped += 1;
                continue;
            }
            if self.rng.random_bool(self.spec.flip) {
                self.flipped += 1;
                out.push(b ^ (1 << self.rng.random_range(0..8u32)));
            } else {
                out.push(b);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_rejects_specs() {
        let s: FaultSpec = "drop=0.01,flip=0.002,seed=7".parse().unwrap();
        assert_eq!(
            s,
            FaultSpec {
                drop: 0.01,
                flip: 0.002,
                seed: 7
            }
        );
        assert!("drop=2".parse::<FaultSpec>().is_err());
        assert!("drip=0.1".parse::<FaultSpec>().is_err());
        assert!("seed=x".parse::<FaultSpec>().is_err());
    }

    #[test]
    fn faults_are_seeded_and_at_the_stated_rate() {
        let spec: FaultSpec = "drop=0.05,flip=0.05,seed=3".parse().unwrap();
        let input = vec![0xA5u8; 100_000];
        let (mut a, mut b) = (vec![], vec![]);
        let mut ia = FaultInjector::new(spec);
        ia.apply(&input, &mut a);
        FaultInjector::new(spec).apply(&input, &mut b);
        assert_eq!(a, b, "same seed, same faults");
        // 5 % +- 5 sigma (sigma = sqrt(n p (1-p)) ~ 69).
        assert!((ia.dropped as i64 - 5000).abs() < 350, "{}", ia.dropped);
        let flipped = a.iter().filter(|&&x| x != 0xA5).count() as u64;
        assert_eq!(flipped, ia.flipped);
        assert!((flipped as i64 - 4750).abs() < 350, "{flipped}");
        assert!(a.iter().all(|&x| (x ^ 0xA5).count_ones() <= 1));
    }
}
