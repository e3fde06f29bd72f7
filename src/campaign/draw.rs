//! Each case's values from (campaign seed, case index) alone.
//!
//! A case's value of one dispersion is drawn from its own random stream: a
//! ChaCha8 generator (rand_chacha) seeded with SplitMix64 of the campaign
//! seed, the case index and the FNV-1a hash of the parameter's name. No
//! state passes from case to case or from one dispersion to the next, so
//! case 7 has the same values in a 10-case and a 100-case run, on any
//! machine, in any shard, in any order of flying; adding a dispersion to a
//! campaign leaves the others' values as they were.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution as _, Normal};

use super::file::{Campaign, Dispersion, Distribution};
use crate::params::decimal_f64;

/// One step of SplitMix64 (Steele, Lea & Flood 2014): a bijective mix of
/// 64 bits, here folding one more word into a seed.
fn splitmix64(state: u64, word: u64) -> u64 {
    let mut z = state ^ word;
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// FNV-1a (64 bit) of a name: a stable number per parameter name.
fn fnv1a(name: &str) -> u64 {
    name.bytes().fold(0xCBF2_9CE4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01B3)
    })
}

/// The random stream of one dispersion in one case.
fn stream(seed: u64, index: usize, param: &str) -> ChaCha8Rng {
    let s = splitmix64(splitmix64(splitmix64(0, seed), index as u64), fnv1a(param));
    ChaCha8Rng::seed_from_u64(s)
}

/// A dispersed value as the parameter holds it (REAL32), or why the draw
/// cannot be flown.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drawn {
    Value(f32),
    /// a normal draw outside the parameter's range, without `clamp`
    OutOfRange(f64),
}

/// The value of `d` in case `index` of a campaign seeded `seed`.
pub fn draw(seed: u64, index: usize, d: &Dispersion) -> Drawn {
    let spec = d.spec();
    let mut rng = stream(seed, index, d.param);
    let x = match &d.dist {
        Distribution::Uniform { min, max } if spec.integer => {
            // whole numbers min..=max (validated as such)
            rng.gen_range((*min as i64)..=(*max as i64)) as f64
        }
        Distribution::Uniform { min, max } => rng.gen_range(*min..*max),
        Distribution::Normal { mean, sd, clamp } => {
            let x = Normal::new(*mean, *sd)
                .expect("sd validated > 0")
                .sample(&mut rng);
            let (lo, hi) = (f64::from(spec.min), f64::from(spec.max));
            if *clamp {
                x.clamp(lo, hi)
            } else if !(lo..=hi).contains(&x) {
                return Drawn::OutOfRange(x);
            } else {
                x
            }
        }
        Distribution::Choice { values } => values[rng.gen_range(0..values.len())],
    };
    // the parameter carries a REAL32: round to it, and keep it inside the
    // range the draw was inside (rounding can step past an end)
    let v = (x as f32).clamp(spec.min, spec.max);
    Drawn::Value(v)
}

/// One case: its index, the script it flies and its dispersed values.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    pub index: usize,
    /// index into [`Campaign::scripts`]
    pub script: usize,
    /// one per dispersion, in the campaign's order
    pub values: Vec<Drawn>,
}

impl Case {
    /// The values as `fly --set` takes them, or the first that cannot be
    /// flown (parameter, drawn value).
    pub fn overrides(&self, c: &Campaign) -> Result<Vec<(String, f32)>, (&'static str, f64)> {
        c.dispersions
            .iter()
            .zip(&self.values)
            .map(|(d, v)| match v {
                Drawn::Value(x) => Ok((d.param.to_string(), *x)),
                Drawn::OutOfRange(x) => Err((d.param, *x)),
            })
            .collect()
    }

    /// Each value as the decimal number it stands for (NaN where the draw
    /// was out of range), in the campaign's order.
    pub fn numbers(&self) -> Vec<f64> {
        self.values
            .iter()
            .map(|v| match v {
                Drawn::Value(x) => decimal_f64(*x),
                Drawn::OutOfRange(_) => f64::NAN,
            })
            .collect()
    }
}

/// Case `index` of the campaign: every script in turn (case i flies script
/// i mod the number of scripts), each dispersion drawn from its own stream.
pub fn case(c: &Campaign, index: usize) -> Case {
    Case {
        index,
        script: index % c.scripts.len(),
        values: c
            .dispersions
            .iter()
            .map(|d| draw(c.seed, index, d))
            .collect(),
    }
}

/// The case indices of shard `i` of `n` (1-based) of `cases` cases: the
/// i-th of n contiguous slices of nearly equal length, so that the shards
/// in order are the whole list.
pub fn shard_range(cases: usize, i: usize, n: usize) -> std::ops::Range<usize> {
    assert!(n >= 1 && (1..=n).contains(&i), "shard {i}/{n}");
    let start = cases * (i - 1) / n;
    let end = cases * i / n;
    start..end
}

#[cfg(test)]
mod tests {
    use super::*;

    fn disp(param: &'static str, dist: Distribution) -> Dispersion {
        Dispersion {
            param,
            dist,
            line: 1,
        }
    }

    #[test]
    fn shards_in_order_are_the_whole_list() {
        for cases in [0usize, 1, 2, 7, 10, 1000, 1001] {
            for n in 1..=7 {
                let mut all = Vec::new();
                for i in 1..=n {
                    let r = shard_range(cases, i, n);
                    assert!(r.len() <= cases.div_ceil(n), "{cases} {i}/{n}");
                    all.extend(r);
                }
                assert_eq!(
                    all,
                    (0..cases).collect::<Vec<_>>(),
                    "{cases} cases, {n} shards"
                );
            }
        }
    }

    #[test]
    fn a_value_depends_on_seed_index_and_name_alone() {
        let d = disp("SIM_DELAY", Distribution::Uniform { min: 0.0, max: 0.1 });
        let other = disp("SIM_DELAY", Distribution::Uniform { min: 0.0, max: 0.1 });
        assert_eq!(draw(5, 7, &d), draw(5, 7, &other));
        // drawing other cases first changes nothing
        let later: Vec<Drawn> = (0..20).map(|i| draw(5, i, &d)).collect();
        assert_eq!(later[7], draw(5, 7, &d));
        assert_ne!(draw(5, 7, &d), draw(6, 7, &d), "the seed matters");
        assert_ne!(draw(5, 7, &d), draw(5, 8, &d), "the index matters");
        let e = disp(
            "SIM_NOISE_ALPHA",
            Distribution::Uniform { min: 0.0, max: 0.1 },
        );
        assert_ne!(draw(5, 7, &d), draw(5, 7, &e), "each name its own stream");
    }

    /// Sample moments of many draws against the distribution's, within
    /// five standard errors.
    #[test]
    fn draws_follow_their_distributions() {
        const N: usize = 20_000;
        const SE: f64 = 5.0;
        let mean_sd = |xs: &[f64]| {
            let m = xs.iter().sum::<f64>() / xs.len() as f64;
            let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1) as f64;
            (m, v.sqrt())
        };
        let values = |d: &Dispersion| -> Vec<f64> {
            (0..N)
                .map(|i| match draw(11, i, d) {
                    Drawn::Value(v) => f64::from(v),
                    Drawn::OutOfRange(x) => panic!("{x} out of range"),
                })
                .collect()
        };
        let u = values(&disp(
            "SIM_DELAY",
            Distribution::Uniform {
                min: 0.01,
                max: 0.05,
            },
        ));
        assert!(u.iter().all(|x| (0.01..=0.05).contains(x)));
        let (m, s) = mean_sd(&u);
        let sd_u = 0.04 / 12f64.sqrt();
        assert!(
            (m - 0.03).abs() < SE * sd_u / (N as f64).sqrt(),
            "uniform mean {m}"
        );
        assert!((s - sd_u).abs() < 0.02 * sd_u, "uniform sd {s}");

        let n = values(&disp(
            "MDL_CL_SCL",
            Distribution::Normal {
                mean: 1.0,
                sd: 0.1,
                clamp: false,
            },
        ));
        let (m, s) = mean_sd(&n);
        assert!(
            (m - 1.0).abs() < SE * 0.1 / (N as f64).sqrt(),
            "normal mean {m}"
        );
        assert!((s - 0.1).abs() < 0.03 * 0.1, "normal sd {s}");

        let k = values(&disp(
            "SIM_SEED",
            Distribution::Uniform { min: 1.0, max: 4.0 },
        ));
        for v in 1..=4 {
            let share = k.iter().filter(|x| **x == f64::from(v)).count() as f64 / N as f64;
            assert!(
                (share - 0.25).abs() < SE * (0.25f64 * 0.75 / N as f64).sqrt(),
                "{v}: {share}"
            );
        }
        let c = values(&disp(
            "SIM_FAULT_TYPE",
            Distribution::Choice {
                values: vec![0.0, 2.0],
            },
        ));
        assert!(c.iter().all(|x| *x == 0.0 || *x == 2.0));
    }

    #[test]
    fn a_normal_draw_is_clamped_or_reported() {
        // SIM_DELAY ≥ 0: a mean at 0 draws below the range half the time
        let free = disp(
            "SIM_DELAY",
            Distribution::Normal {
                mean: 0.0,
                sd: 0.01,
                clamp: false,
            },
        );
        let clamped = disp(
            "SIM_DELAY",
            Distribution::Normal {
                mean: 0.0,
                sd: 0.01,
                clamp: true,
            },
        );
        let mut outside = 0;
        for i in 0..200 {
            match (draw(3, i, &free), draw(3, i, &clamped)) {
                (Drawn::OutOfRange(x), Drawn::Value(v)) => {
                    assert!(x < 0.0);
                    assert_eq!(v, 0.0);
                    outside += 1;
                }
                (Drawn::Value(a), Drawn::Value(b)) => assert_eq!(a, b),
                other => panic!("{other:?}"),
            }
        }
        assert!((50..150).contains(&outside), "{outside} of 200 below 0");
    }
}
