//! Confidence intervals for the summaries of an experiment (SPEC §5, §7): how far
//! a percentile of steps to convergence, the interquartile mean of them and the share of
//! sessions that did not converge could move under another draw of the sessions.
//!
//! The figures' intervals are percentile bootstraps over sessions: [`RESAMPLES`] resamples,
//! each drawing [`CriterionSample::sessions`] sessions with replacement from all of them,
//! converged or not, and computing the statistic exactly as its point estimate is computed —
//! over the converged sessions of the resample. The interval is the pair of the resampled
//! statistics' `(1 − c) / 2` and `(1 + c) / 2` quantiles (linear interpolation) for
//! confidence `c`.
//!
//! A resample in which no session converged has no figure. It ranks above every figure — a
//! sample whose sessions never converge is slower than any that converges — so when such
//! resamples reach the upper quantile the interval is open above ([`Interval::hi`] is
//! `None`). They never reach the lower one while a session converged: a resample misses all
//! `k` converged sessions with probability about `e^-k`, at most 37 %, below the lower
//! quantile's 50 % at any confidence. A sample without a converged session has no interval.
//!
//! The draws are deterministic: one [`Stream`] whose key is the FNV-1a hash of the
//! criterion's name and whose index is the number of sessions, so the same sample always has
//! the same interval, and two samples of the same criterion and size share their draws.
//!
//! The share of sessions that did not converge gets Wilson's score interval, which stays
//! inside [0, 1] and is sound at 0 or all sessions, where the bootstrap collapses to a point.

use super::summary::percentile;
use super::CriterionSample;
use crate::rng::{below, Stream};

/// Resamples of each bootstrap: the quantiles at 2.5 % and 97.5 % then rest on about 50
/// resampled values each, which moves an endpoint by well under its own sampling error.
pub const RESAMPLES: usize = 2000;

/// A statistic of a resample: a function of its converged sessions' sorted steps to
/// convergence, `None` where it has no figure.
pub type Statistic<'a> = dyn Fn(&[u64]) -> Option<f64> + 'a;

/// A confidence interval of a figure; `lo <= hi` when both are given.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Interval {
    /// `None`: no interval, as no session converged.
    pub lo: Option<f64>,
    /// `None` with `lo` given: open above, as resamples without a figure rank above all.
    pub hi: Option<f64>,
}

impl Interval {
    /// No interval: the sample has no figure.
    pub const NONE: Interval = Interval { lo: None, hi: None };
}

/// The interquartile mean of sorted `values`: the mean of their middle 50 %, each value
/// weighing the share of its unit of rank that lies between ranks `n / 4` and `3n / 4`, so a
/// value straddling a quartile counts in part. When `n` is a multiple of 4 this is the mean of
/// the middle `n / 2` values, as rliable's `aggregate_iqm` (scipy's `trim_mean(x, 0.25)`)
/// computes it; otherwise that trims `⌊n / 4⌋` whole values at each end. `None` for no values.
pub fn iqm(sorted: &[u64]) -> Option<f64> {
    let n = sorted.len();
    if n == 0 {
        return None;
    }
    let (from, to) = (n as f64 / 4.0, 3.0 * n as f64 / 4.0);
    let first = from.floor() as usize;
    let last = (to.ceil() as usize).min(n);
    let sum: f64 = (first..last)
        .map(|i| {
            let weight = (to.min(i as f64 + 1.0) - from.max(i as f64)).max(0.0);
            weight * sorted[i] as f64
        })
        .sum();
    Some(sum / (to - from))
}

/// Percentile-bootstrap intervals at confidence `confidence` (in (0, 1)) for each of
/// `statistics`, each a function of the sorted steps to convergence of a resample's converged
/// sessions (as [`CriterionSample::percentile`] is of the sample's). All statistics see the
/// same resamples. A sample without sessions has no intervals.
pub fn bootstrap(
    sample: &CriterionSample,
    confidence: f64,
    statistics: &[&Statistic<'_>],
) -> Vec<Interval> {
    if sample.sessions() == 0 {
        return vec![Interval::NONE; statistics.len()];
    }
    resample(sample, stream_key(sample.criterion()), statistics)
        .into_iter()
        .map(|values| interval_of(values, confidence))
        .collect()
}

/// The key of a criterion's bootstrap stream: the FNV-1a hash of its name.
pub fn stream_key(criterion: &str) -> u64 {
    fnv1a(criterion.as_bytes())
}

/// Each of `statistics` on each of [`RESAMPLES`] resamples of `sample`, in resample order;
/// the draws come from the [`Stream`] of `key` and the number of sessions. Empty lists for a
/// sample without sessions.
pub fn resample(
    sample: &CriterionSample,
    key: u64,
    statistics: &[&Statistic<'_>],
) -> Vec<Vec<Option<f64>>> {
    let n = sample.sessions() as usize;
    let mut values: Vec<Vec<Option<f64>>> = vec![Vec::with_capacity(RESAMPLES); statistics.len()];
    if n == 0 {
        return values;
    }
    // The converged sessions in order of their steps: a resample's sorted steps are then this
    // order with each session repeated as often as it was drawn, with no sort per resample.
    let mut order: Vec<(u64, usize)> = (0..n)
        .filter_map(|i| sample.session(i).0.map(|c| (c.steps, i)))
        .collect();
    order.sort_unstable();
    let mut stream = Stream::for_session(key, n as u32);
    let mut drawn = vec![0u32; n];
    let mut steps: Vec<u64> = Vec::with_capacity(n);
    for _ in 0..RESAMPLES {
        drawn.fill(0);
        for _ in 0..n {
            drawn[below(stream.draw(), n as u32) as usize] += 1;
        }
        steps.clear();
        for &(s, i) in &order {
            steps.extend(std::iter::repeat_n(s, drawn[i] as usize));
        }
        for (statistic, values) in statistics.iter().zip(&mut values) {
            values.push(statistic(&steps));
        }
    }
    values
}

/// The percentile interval at confidence `confidence` of resampled values, where `None` (no
/// figure) ranks above every figure.
pub fn interval_of(mut values: Vec<Option<f64>>, confidence: f64) -> Interval {
    if values.is_empty() {
        return Interval::NONE;
    }
    values.sort_unstable_by(|a, b| match (a, b) {
        (Some(a), Some(b)) => a.total_cmp(b),
        (a, b) => b.is_some().cmp(&a.is_some()),
    });
    let tail = (1.0 - confidence) / 2.0;
    Interval {
        lo: quantile(&values, tail),
        hi: quantile(&values, 1.0 - tail),
    }
}

/// The `p`-quantile (in [0, 1]) of `sorted`, figures first: linear interpolation between the
/// two order statistics around it, `None` when either has no figure.
fn quantile(sorted: &[Option<f64>], p: f64) -> Option<f64> {
    let pos = p * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    let (a, b) = (sorted[lo]?, sorted[hi]?);
    // An infinite end (a ratio or difference against no figure, `compare`) is the
    // quantile: interpolating towards it would give NaN, and the interval only widens.
    Some(if a == b || a.is_infinite() {
        a
    } else if b.is_infinite() {
        b
    } else {
        a + (b - a) * (pos - lo as f64)
    })
}

/// The interval of the `q`-th percentile of steps to convergence ([`bootstrap`]).
pub fn percentile_interval(sample: &CriterionSample, q: f64, confidence: f64) -> Interval {
    bootstrap(sample, confidence, &[&|steps: &[u64]| percentile(steps, q)])[0]
}

/// Wilson's score interval for a proportion of `count` in `trials`, at confidence
/// `confidence` (in (0, 1)); `None` for no trials.
pub fn wilson(count: u32, trials: u32, confidence: f64) -> Option<(f64, f64)> {
    if trials == 0 {
        return None;
    }
    let n = f64::from(trials);
    let p = f64::from(count) / n;
    let z = normal_quantile(0.5 + confidence / 2.0);
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    Some(((centre - half).max(0.0), (centre + half).min(1.0)))
}

/// Every interval of one criterion's sample at one confidence, as the reports show them.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CriterionIntervals {
    /// In percent, as given to `--ci`.
    pub ci: f64,
    /// Per percentile asked for, in the order asked: `(q, interval)`.
    #[serde(skip)]
    pub percentiles: Vec<(f64, Interval)>,
    /// The interquartile mean of steps to convergence over converged sessions ([`iqm`]).
    pub iqm: Option<f64>,
    pub iqm_interval: Interval,
    /// Wilson's interval of the share of sessions that did not converge.
    pub not_converged_share: Option<(f64, f64)>,
}

impl CriterionIntervals {
    /// The intervals of `sample`'s percentiles `qs` and of its IQM at confidence `ci` percent
    /// (in (0, 100)), all from the same resamples.
    pub fn new(sample: &CriterionSample, qs: &[f64], ci: f64) -> CriterionIntervals {
        let confidence = ci / 100.0;
        let percentiles: Vec<Box<Statistic<'static>>> = qs
            .iter()
            .map(|&q| Box::new(move |s: &[u64]| percentile(s, q)) as Box<_>)
            .collect();
        let mut statistics: Vec<&Statistic<'_>> = percentiles.iter().map(|f| f.as_ref()).collect();
        statistics.push(&iqm);
        let mut intervals = bootstrap(sample, confidence, &statistics);
        let iqm_interval = intervals.pop().unwrap_or(Interval::NONE);
        let mut steps: Vec<u64> = (0..sample.sessions() as usize)
            .filter_map(|i| sample.session(i).0.map(|c| c.steps))
            .collect();
        steps.sort_unstable();
        CriterionIntervals {
            ci,
            percentiles: qs.iter().copied().zip(intervals).collect(),
            iqm: iqm(&steps),
            iqm_interval,
            not_converged_share: wilson(sample.not_converged(), sample.sessions(), confidence),
        }
    }

    /// The interval of percentile `q`, if it was asked for.
    pub fn percentile(&self, q: f64) -> Interval {
        self.percentiles
            .iter()
            .find(|(p, _)| *p == q)
            .map_or(Interval::NONE, |&(_, i)| i)
    }
}

/// The standard normal distribution's `p`-quantile, for `p` in (0, 1), by Acklam's rational
/// approximation (relative error below 1.2e-9: far below what an interval's endpoints show).
fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        let num = ((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5];
        let den = (((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0;
        num / den
    };
    const LOW: f64 = 0.024_25;
    if p < LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - LOW {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        let num = (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q;
        let den = ((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0;
        num / den
    }
}

/// FNV-1a, 64 bit: fixed forever, so an interval never changes between releases.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |hash, &byte| {
        (hash ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::{Converged, SampleBuilder};

    fn sample(name: &str, steps: &[Option<u64>]) -> CriterionSample {
        let mut sample = SampleBuilder::new(name);
        for &s in steps {
            sample.push(s.map(|steps| Converged { steps, feedback: 0 }), 0);
        }
        sample.finish()
    }

    #[test]
    fn normal_quantiles_match_the_tables() {
        for (p, z) in [
            (0.5, 0.0),
            (0.975, 1.959_963_985),
            (0.995, 2.575_829_304),
            (0.95, 1.644_853_627),
            (0.01, -2.326_347_874),
        ] {
            assert!(
                (normal_quantile(p) - z).abs() < 1e-8,
                "{p}: {}",
                normal_quantile(p)
            );
        }
    }

    /// Against the formula worked by hand (and statsmodels' `proportion_confint(method =
    /// "wilson")`).
    #[test]
    fn wilson_intervals_match_hand_computed_values() {
        let close = |(a, b): (f64, f64), (c, d): (f64, f64)| {
            assert!((a - c).abs() < 1e-6 && (b - d).abs() < 1e-6, "{a} {b}");
        };
        // 0 of 10: [0, z² / (n + z²)] = [0, 3.8415 / 13.8415].
        close(wilson(0, 10, 0.95).unwrap(), (0.0, 0.277_532));
        // 5 of 10: 0.5 ± 1.96 · sqrt(0.025 + 0.009604) / 1.38415.
        close(wilson(5, 10, 0.95).unwrap(), (0.236_593, 0.763_407));
        // 10 of 10 mirrors 0 of 10.
        close(wilson(10, 10, 0.95).unwrap(), (0.722_468, 1.0));
        close(wilson(6, 1000, 0.95).unwrap(), (0.002_753, 0.013_028));
        assert_eq!(wilson(0, 0, 0.95), None);
        // A wider confidence gives a wider interval.
        let (a, b) = wilson(5, 10, 0.99).unwrap();
        assert!(a < 0.236 && b > 0.764);
    }

    #[test]
    fn the_iqm_weighs_the_quartiles_edges_in_part() {
        assert_eq!(iqm(&[]), None);
        assert_eq!(iqm(&[7]), Some(7.0));
        // n = 4: the middle two, as rliable.
        assert_eq!(iqm(&[1, 2, 3, 100]), Some(2.5));
        assert_eq!(iqm(&[1, 2, 3, 4, 5, 6, 7, 1000]), Some(4.5));
        // n = 5: ranks 1.25..3.75, weights 0.75, 1, 0.75 on 2, 3, 4: (1.5 + 3 + 3) / 2.5.
        assert!((iqm(&[1, 2, 3, 4, 500]).unwrap() - 3.0).abs() < 1e-12);
        // n = 6: ranks 1.5..4.5: 0.5 · 20 + 30 + 40 + 0.5 · 50 over 3.
        assert!((iqm(&[10, 20, 30, 40, 50, 60]).unwrap() - 35.0).abs() < 1e-12);
        assert!((iqm(&[1, 1, 2, 9, 9, 9]).unwrap() - 16.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn intervals_are_deterministic_and_bracket_the_estimate() {
        let steps: Vec<Option<u64>> = (0..200u64)
            .map(|i| (i % 10 != 0).then_some((i * 7919) % 1000))
            .collect();
        let s = sample("sort4", &steps);
        let a = CriterionIntervals::new(&s, &[50.0, 99.0], 95.0);
        assert_eq!(a, CriterionIntervals::new(&s, &[50.0, 99.0], 95.0));
        for q in [50.0, 99.0] {
            let (lo, hi) = (a.percentile(q).lo.unwrap(), a.percentile(q).hi.unwrap());
            let point = s.percentile(q).unwrap();
            assert!(lo <= point && point <= hi, "p{q}: {lo} {point} {hi}");
            assert!(lo < hi);
        }
        let (lo, hi) = (a.iqm_interval.lo.unwrap(), a.iqm_interval.hi.unwrap());
        assert!(lo < a.iqm.unwrap() && a.iqm.unwrap() < hi);
        // A narrower confidence is inside the wider one: the same resamples, nearer quantiles.
        let b = percentile_interval(&s, 50.0, 0.5);
        assert!(b.lo.unwrap() >= a.percentile(50.0).lo.unwrap());
        assert!(b.hi.unwrap() <= a.percentile(50.0).hi.unwrap());
        assert_eq!(b, percentile_interval(&s, 50.0, 0.5));
        // Another criterion's name draws other resamples.
        let other = sample("sort5", &steps);
        assert_ne!(
            CriterionIntervals::new(&other, &[50.0], 95.0).iqm_interval,
            a.iqm_interval
        );
        // 20 of 200 did not converge.
        let (lo, hi) = a.not_converged_share.unwrap();
        assert!(lo < 0.1 && 0.1 < hi);
    }

    /// Every session alike: every resample is the sample, the interval a point.
    #[test]
    fn a_sample_of_equal_sessions_has_a_point_interval() {
        let s = sample("c", &[Some(42); 30]);
        let i = percentile_interval(&s, 99.0, 0.95);
        assert_eq!(
            i,
            Interval {
                lo: Some(42.0),
                hi: Some(42.0)
            }
        );
    }

    /// One session of three converged: a resample has none with probability (2/3)³ ≈ 0.30,
    /// above the 2.5 % of the upper tail and below the 97.5 % of the lower one.
    #[test]
    fn resamples_without_a_converged_session_open_the_interval_above() {
        let s = sample("c", &[Some(10), None, None]);
        assert_eq!(
            percentile_interval(&s, 50.0, 0.95),
            Interval {
                lo: Some(10.0),
                hi: None
            }
        );
        // One of 100 converged: a resample misses it with probability 0.99^100 ≈ e^-1, below
        // the lower tail's 50 % even at the lowest confidence, so the interval has its lower end.
        let mut steps = vec![None; 99];
        steps.push(Some(5));
        let one = sample("c", &steps);
        assert_eq!(
            percentile_interval(&one, 50.0, 0.95),
            Interval {
                lo: Some(5.0),
                hi: None
            }
        );
        // At 1 %, the upper quantile (50.5 %) lies among the resamples that have a figure.
        assert_eq!(
            percentile_interval(&one, 50.0, 0.01),
            Interval {
                lo: Some(5.0),
                hi: Some(5.0)
            }
        );
        let none = sample("c", &[None, None]);
        assert_eq!(percentile_interval(&none, 50.0, 0.95), Interval::NONE);
        assert_eq!(
            percentile_interval(&sample("c", &[]), 50.0, 0.95),
            Interval::NONE
        );
    }

    /// The resampled statistic is the point estimate's definition: a resample that draws every
    /// session once is the sample, and the two-session sample's resamples can only give the
    /// three values of their percentile.
    #[test]
    fn resamples_compute_the_statistic_as_the_estimate_does() {
        let s = sample("c", &[Some(100), Some(300)]);
        let i = percentile_interval(&s, 50.0, 0.95);
        // Resamples {100, 100}, {100, 300}, {300, 300}: medians 100, 200, 300.
        assert_eq!(
            i,
            Interval {
                lo: Some(100.0),
                hi: Some(300.0)
            }
        );
        let seen = std::cell::RefCell::new(Vec::new());
        bootstrap(
            &s,
            0.95,
            &[&|steps: &[u64]| {
                seen.borrow_mut().push(steps.to_vec());
                percentile(steps, 50.0)
            }],
        );
        let seen = seen.into_inner();
        assert_eq!(seen.len(), RESAMPLES);
        assert!(seen
            .iter()
            .all(|r| [vec![100, 100], vec![100, 300], vec![300, 300]].contains(r)));
        // Each pair is drawn about half of the time (Binomial(2000, 1/2), sd ≈ 22).
        let mixed = seen.iter().filter(|r| r[0] != r[1]).count();
        assert!((mixed as f64 - 1000.0).abs() < 5.0 * 22.4, "{mixed}");
    }
}
