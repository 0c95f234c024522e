//! The statistics of the tables: seeds are the independent unit.
//!
//! Every method of a family runs the same test tasks under the same environment seeds, so an
//! episode of one method has a twin in every other method. The per-seed total `T_k` (the sum
//! of the rewards of all test tasks run with seed `k`) is what varies independently from one
//! seed to the next; the table's figure is `Σ_k T_k`.
//!
//! - **Interval of a total**: a percentile bootstrap over seeds. Draw `n` seeds with
//!   replacement from the `n` seeds run, sum their totals, repeat [`BOOTSTRAP_RESAMPLES`] times
//!   from a seeded generator, and take the 2.5 % and 97.5 % quantiles of those sums. The
//!   interval is on the table's scale (a sum over `n` seeds).
//! - **Paired difference** of two methods: the same bootstrap on the per-seed differences
//!   `T_k(a) − T_k(b)`, which removes what the two methods share on a seed (the start states,
//!   how hard the task is from there).
//! - **Verdict** of an ordering `a > b`: *holds* when the difference's interval lies above zero,
//!   *fails* when it lies below, *not resolved* when it contains zero, and no verdict beyond the
//!   plain comparison of totals when there are too few seeds for an interval.
//!
//! With fewer than [`MIN_SEEDS_FOR_INTERVAL`] seeds no interval is claimed at all: a bootstrap
//! over two or three units says nothing a reader can lean on. With the paper's five seeds the
//! bootstrap distribution takes at most 126 distinct values, so the interval is coarse; the
//! report says how many seeds stand behind each one.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

/// Bootstrap resamples per interval.
pub const BOOTSTRAP_RESAMPLES: usize = 10_000;

/// Fewest seeds for which an interval is given.
pub const MIN_SEEDS_FOR_INTERVAL: usize = 5;

/// Coverage of the intervals.
pub const CONFIDENCE: f64 = 0.95;

/// A two-sided interval `[lo, hi]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Interval {
    /// Whether `x` lies inside (ends included).
    pub fn contains(&self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }
}

/// The percentile-bootstrap interval of the sum of `per_seed` ([`CONFIDENCE`] coverage,
/// [`BOOTSTRAP_RESAMPLES`] resamples drawn from a generator seeded with `seed`), or `None` with
/// fewer than [`MIN_SEEDS_FOR_INTERVAL`] values or a non-finite one.
pub fn bootstrap_sum(per_seed: &[f64], seed: u64) -> Option<Interval> {
    let n = per_seed.len();
    if n < MIN_SEEDS_FOR_INTERVAL || per_seed.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let mut sums = resampled_sums(per_seed, seed);
    sums.sort_by(f64::total_cmp);
    let tail = (1.0 - CONFIDENCE) / 2.0;
    Some(Interval {
        lo: quantile(&sums, tail),
        hi: quantile(&sums, 1.0 - tail),
    })
}

/// [`BOOTSTRAP_RESAMPLES`] sums of `n` values drawn with replacement from the `n` given, in
/// the order drawn.
fn resampled_sums(values: &[f64], seed: u64) -> Vec<f64> {
    let n = values.len();
    let mut rng = StdRng::seed_from_u64(seed);
    (0..BOOTSTRAP_RESAMPLES)
        .map(|_| (0..n).map(|_| values[rng.random_range(0..n)]).sum())
        .collect()
}

/// The `p`-quantile of sorted values, interpolated linearly between order statistics.
pub(crate) fn quantile(sorted: &[f64], p: f64) -> f64 {
    let pos = p * (sorted.len() - 1) as f64;
    let (i, frac) = (pos.floor() as usize, pos.fract());
    match sorted.get(i + 1) {
        Some(next) => sorted[i] + frac * (next - sorted[i]),
        None => sorted[i],
    }
}

/// What the paired interval says of an ordering `a > b`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// The difference's interval lies above zero.
    Holds,
    /// The difference's interval lies below zero.
    Fails,
    /// The interval contains zero.
    NotResolved,
    /// Too few seeds for an interval: only the totals' comparison is known.
    NoInterval,
}

impl Verdict {
    /// The word the tables print.
    pub fn word(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::Fails => "fails",
            Verdict::NotResolved => "not resolved",
            Verdict::NoInterval => "no interval",
        }
    }
}

/// The paired difference of two methods over the same seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairedDifference {
    /// `Σ_k (T_k(a) − T_k(b))`: the difference of the two totals.
    pub total: f64,
    /// Its bootstrap interval, when there are enough seeds.
    pub interval: Option<Interval>,
    /// What the interval says of `a > b`.
    pub verdict: Verdict,
    /// Seeds paired.
    pub seeds: usize,
}

/// The paired difference `a − b` of per-seed totals given in the same seed order, or `None`
/// when the lengths differ (the two methods did not run the same seeds).
pub fn paired_difference(a: &[f64], b: &[f64], seed: u64) -> Option<PairedDifference> {
    if a.len() != b.len() || a.is_empty() {
        return None;
    }
    let diffs: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let interval = bootstrap_sum(&diffs, seed);
    let verdict = match interval {
        None => Verdict::NoInterval,
        Some(i) if i.lo > 0.0 => Verdict::Holds,
        Some(i) if i.hi < 0.0 => Verdict::Fails,
        Some(_) => Verdict::NotResolved,
    };
    Some(PairedDifference {
        total: diffs.iter().sum(),
        interval,
        verdict,
        seeds: diffs.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_interval_brackets_the_sum_and_narrows_with_agreeing_seeds() {
        let wide = [100.0, 900.0, 300.0, 700.0, 500.0];
        let i = bootstrap_sum(&wide, 7).expect("five seeds give an interval");
        let sum: f64 = wide.iter().sum();
        assert!(i.contains(sum), "{i:?} around {sum}");
        assert!(
            i.lo > 5.0 * 100.0 && i.hi < 5.0 * 900.0,
            "inside the extremes: {i:?}"
        );
        let narrow = [480.0, 520.0, 500.0, 510.0, 490.0];
        let j = bootstrap_sum(&narrow, 7).expect("interval");
        assert!(j.hi - j.lo < 0.2 * (i.hi - i.lo), "{j:?} vs {i:?}");
    }

    #[test]
    fn the_same_seed_draws_the_same_resamples_and_another_seed_others() {
        let xs = [1.0, 5.0, 2.0, 8.0, 3.0, 9.0];
        assert_eq!(bootstrap_sum(&xs, 3), bootstrap_sum(&xs, 3));
        assert_eq!(resampled_sums(&xs, 3), resampled_sums(&xs, 3));
        assert_ne!(resampled_sums(&xs, 3), resampled_sums(&xs, 4));
    }

    #[test]
    fn too_few_or_non_finite_seeds_claim_no_interval() {
        assert_eq!(bootstrap_sum(&[1.0, 2.0], 0), None);
        assert_eq!(bootstrap_sum(&[1.0, 2.0, 3.0, 4.0], 0), None);
        assert_eq!(bootstrap_sum(&[1.0, 2.0, f64::NAN, 4.0, 5.0], 0), None);
        let d = paired_difference(&[5.0, 6.0], &[1.0, 2.0], 0).expect("same seeds");
        assert_eq!(d.verdict, Verdict::NoInterval);
        assert_eq!(d.total, 8.0);
        assert_eq!(paired_difference(&[1.0], &[1.0, 2.0], 0), None);
    }

    #[test]
    fn pairing_resolves_what_the_unpaired_spreads_hide() {
        // Seeds differ a lot in difficulty, but `a` beats `b` by about 50 on every one.
        let b = [100.0, 2000.0, 600.0, 1500.0, 50.0];
        let a: Vec<f64> = b
            .iter()
            .zip([40.0, 60.0, 55.0, 45.0, 50.0])
            .map(|(x, d)| x + d)
            .collect();
        let (ia, ib) = (bootstrap_sum(&a, 1).unwrap(), bootstrap_sum(&b, 1).unwrap());
        assert!(
            ia.lo < ib.hi,
            "the unpaired intervals overlap: {ia:?} {ib:?}"
        );
        let d = paired_difference(&a, &b, 1).unwrap();
        assert_eq!(d.verdict, Verdict::Holds, "{d:?}");
        assert!((d.total - 250.0).abs() < 1e-9);
        let r = paired_difference(&b, &a, 1).unwrap();
        assert_eq!(r.verdict, Verdict::Fails);
    }

    #[test]
    fn a_difference_that_changes_sign_is_not_resolved() {
        let a = [10.0, -300.0, 20.0, 250.0, -5.0];
        let b = [0.0; 5];
        let d = paired_difference(&a, &b, 2).unwrap();
        assert_eq!(d.verdict, Verdict::NotResolved, "{d:?}");
        assert!(d.interval.unwrap().contains(0.0));
    }

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let xs = [0.0, 10.0, 20.0, 30.0];
        assert_eq!(quantile(&xs, 0.0), 0.0);
        assert_eq!(quantile(&xs, 1.0), 30.0);
        assert!((quantile(&xs, 0.5) - 15.0).abs() < 1e-12);
    }
}
