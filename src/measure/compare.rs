//! Two samples of one criterion compared (SPEC §5's figures; `tics compare`): each side's
//! figure with its interval, the ratio B / A with a bootstrap interval, and whether the
//! interval of the difference B − A excludes zero.
//!
//! Each side's interval is the one `tics report --ci` prints for it ([`super::interval`]).
//! The ratio and the difference come from pairing resample `r` of A with resample `r` of B,
//! where B is resampled again from a stream of its own ([`COMPARE_KEY`]), so the two sides'
//! draws are independent even when the samples have the same criterion and size (which would
//! otherwise give them the same draws). The interval is the percentile interval of the
//! [`RESAMPLES`](super::RESAMPLES) paired values.
//!
//! A resample without a figure (no converged session) is slower than any figure, as in
//! [`super::interval`]: a B without a figure against an A with one has no ratio and ranks
//! above every ratio (the interval opens above), an A without one against a B with one gives
//! the ratio 0 and the difference −∞; neither side with a figure ranks above all. A figure of
//! 0 steps (every resampled session converged at its first episode) against 0 is a ratio of 1.

use super::interval::{interval_of, iqm, resample, stream_key, Interval, Statistic};
use super::summary::percentile;
use super::CriterionSample;
use crate::Error;

/// What is compared: a percentile of steps to convergence over converged sessions, or their
/// interquartile mean.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Figure {
    /// `p50`, `p99`: the percentile, from 0 to 100.
    Percentile(f64),
    /// `iqm`.
    Iqm,
}

impl Figure {
    /// The figures `tics compare` shows unless told otherwise.
    pub const DEFAULT: [Figure; 4] = [
        Figure::Percentile(50.0),
        Figure::Percentile(90.0),
        Figure::Percentile(99.0),
        Figure::Iqm,
    ];

    /// `p99`, `p12.5`, `iqm`.
    pub fn name(self) -> String {
        match self {
            Figure::Percentile(q) => format!("p{q}"),
            Figure::Iqm => "iqm".to_string(),
        }
    }

    /// The figure of a sample's sorted steps to convergence over converged sessions.
    pub fn of(self, sorted: &[u64]) -> Option<f64> {
        match self {
            Figure::Percentile(q) => percentile(sorted, q),
            Figure::Iqm => iqm(sorted),
        }
    }
}

impl std::str::FromStr for Figure {
    type Err = Error;

    fn from_str(text: &str) -> Result<Figure, Error> {
        let bad = || {
            Error::param(
                "statistics",
                format!("`{text}` is not a figure; give `iqm` or a percentile such as `p99` (from p0 to p100)"),
            )
        };
        if text == "iqm" {
            return Ok(Figure::Iqm);
        }
        let q: f64 = text
            .strip_prefix('p')
            .and_then(|q| q.parse().ok())
            .ok_or_else(bad)?;
        if (0.0..=100.0).contains(&q) {
            Ok(Figure::Percentile(q))
        } else {
            Err(bad())
        }
    }
}

/// The key B's second resampling is drawn from, hashed with the criterion's name.
pub const COMPARE_KEY: &str = "tics compare, side B:";

/// One side of a comparison.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Side {
    pub value: Option<f64>,
    pub interval: Interval,
    pub sessions: u32,
    pub not_converged: u32,
}

/// One figure of two samples compared.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Comparison {
    pub figure: Figure,
    pub a: Side,
    pub b: Side,
    /// B / A; `None` when either has no figure.
    pub ratio: Option<f64>,
    pub ratio_interval: Interval,
    /// The interval of B − A; `lo` may be −∞.
    pub difference: Interval,
    /// The interval of the difference excludes zero.
    pub differs: bool,
}

/// Compares `figures` of `a` and `b` at confidence `confidence` (in (0, 1)).
pub fn compare(
    a: &CriterionSample,
    b: &CriterionSample,
    figures: &[Figure],
    confidence: f64,
) -> Vec<Comparison> {
    let statistics: Vec<Box<Statistic<'static>>> = figures
        .iter()
        .map(|&f| Box::new(move |s: &[u64]| f.of(s)) as Box<_>)
        .collect();
    let statistics: Vec<&Statistic<'_>> = statistics.iter().map(|f| f.as_ref()).collect();
    let of_a = resample(a, stream_key(a.criterion()), &statistics);
    let of_b = resample(b, stream_key(b.criterion()), &statistics);
    let key_b = stream_key(&format!("{COMPARE_KEY}{}", b.criterion()));
    let paired_b = resample(b, key_b, &statistics);
    let (sorted_a, sorted_b) = (sorted_steps(a), sorted_steps(b));
    figures
        .iter()
        .enumerate()
        .map(|(k, &figure)| {
            let pairs = || of_a[k].iter().zip(&paired_b[k]);
            let ratio_interval =
                interval_of(pairs().map(|(&x, &y)| ratio(x, y)).collect(), confidence);
            let difference = interval_of(
                pairs().map(|(&x, &y)| difference(x, y)).collect(),
                confidence,
            );
            let side = |sample: &CriterionSample, sorted: &[u64], values: &[Option<f64>]| Side {
                value: figure.of(sorted),
                interval: interval_of(values.to_vec(), confidence),
                sessions: sample.sessions(),
                not_converged: sample.not_converged(),
            };
            let (a, b) = (side(a, &sorted_a, &of_a[k]), side(b, &sorted_b, &of_b[k]));
            Comparison {
                figure,
                ratio: match (a.value, b.value) {
                    (Some(x), Some(y)) => ratio(Some(x), Some(y)),
                    _ => None,
                },
                a,
                b,
                ratio_interval,
                difference,
                differs: difference.lo.is_some_and(|lo| lo > 0.0)
                    || difference.hi.is_some_and(|hi| hi < 0.0),
            }
        })
        .collect()
}

/// The converged sessions' steps to convergence, sorted.
fn sorted_steps(sample: &CriterionSample) -> Vec<u64> {
    let mut steps: Vec<u64> = (0..sample.sessions() as usize)
        .filter_map(|i| sample.session(i).0.map(|c| c.steps))
        .collect();
    steps.sort_unstable();
    steps
}

/// B / A of two resampled figures (module docs for the ones without a figure).
fn ratio(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(0.0), Some(y)) => Some(if y == 0.0 { 1.0 } else { f64::INFINITY }),
        (Some(x), Some(y)) => Some(y / x),
        (None, Some(_)) => Some(0.0),
        (_, None) => None,
    }
}

/// B − A of two resampled figures.
fn difference(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(x), Some(y)) => Some(y - x),
        (None, Some(_)) => Some(f64::NEG_INFINITY),
        (_, None) => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::{Converged, SampleBuilder};
    use crate::rng::{below, Stream};

    /// A sample of `n` sessions whose steps are `base` plus a uniform draw below `spread`;
    /// every `unconverged`-th session (if any) did not converge.
    fn sample(n: u32, base: u64, spread: u32, unconverged: u32, seed: u64) -> CriterionSample {
        let mut stream = Stream::for_session(seed, 0);
        let mut builder = SampleBuilder::new("sort4");
        for i in 0..n {
            let steps = base + u64::from(below(stream.draw(), spread));
            let converged = (unconverged == 0 || i % unconverged != 0)
                .then_some(Converged { steps, feedback: 0 });
            builder.push(converged, 0);
        }
        builder.finish()
    }

    #[test]
    fn a_sample_against_itself_does_not_differ_and_has_ratio_one() {
        let a = sample(400, 1000, 500, 0, 1);
        for c in compare(&a, &a, &Figure::DEFAULT, 0.95) {
            assert_eq!(c.ratio, Some(1.0));
            let (lo, hi) = (c.ratio_interval.lo.unwrap(), c.ratio_interval.hi.unwrap());
            assert!(lo < 1.0 && 1.0 < hi, "{c:?}");
            assert!(!c.differs, "{c:?}");
            assert_eq!(c.a, c.b, "the same sample has the same figure and interval");
        }
    }

    #[test]
    fn a_shift_far_beyond_the_noise_differs_and_is_measured() {
        // B's steps are A's distribution shifted by 1000: every figure's ratio is about
        // (x + 1000) / x, far outside the noise of 400 sessions.
        let a = sample(400, 1000, 500, 0, 1);
        let b = sample(400, 2000, 500, 0, 2);
        for c in compare(&a, &b, &Figure::DEFAULT, 0.95) {
            assert!(c.differs, "{c:?}");
            let ratio = c.ratio.unwrap();
            let (x, y) = (c.a.value.unwrap(), c.b.value.unwrap());
            assert_eq!(ratio, y / x);
            assert!(c.ratio_interval.lo.unwrap() <= ratio && ratio <= c.ratio_interval.hi.unwrap());
            assert!(c.difference.lo.unwrap() > 0.0);
        }
        // And the other way round, a negative difference.
        for c in compare(&b, &a, &Figure::DEFAULT, 0.95) {
            assert!(c.differs && c.difference.hi.unwrap() < 0.0, "{c:?}");
        }
    }

    #[test]
    fn each_side_has_the_interval_the_report_prints() {
        let a = sample(300, 500, 300, 7, 3);
        let b = sample(300, 520, 300, 5, 4);
        let report =
            |s: &CriterionSample| crate::measure::CriterionIntervals::new(s, &[99.0], 95.0);
        let c = compare(&a, &b, &[Figure::Percentile(99.0), Figure::Iqm], 0.95);
        assert_eq!(c[0].a.interval, report(&a).percentile(99.0));
        assert_eq!(c[0].b.interval, report(&b).percentile(99.0));
        assert_eq!(c[1].b.interval, report(&b).iqm_interval);
        assert_eq!(c[0].a.not_converged, a.not_converged());
    }

    /// Two independent samples of one distribution differ at 95 % in about 5 % of pairs. With
    /// 200 pairs the count of false alarms is Binomial(200, 0.05) if the interval is exact:
    /// mean 10, sd 3.1; 25 (mean + 4.9 sd) bounds it well above chance, and a method that
    /// shared draws between the sides or ignored one side's noise would exceed it.
    #[test]
    fn independent_samples_of_one_distribution_rarely_differ() {
        let mut alarms = 0;
        for pair in 0..200 {
            let a = sample(200, 100, 400, 0, 10 + 2 * pair);
            let b = sample(200, 100, 400, 0, 11 + 2 * pair);
            alarms += usize::from(compare(&a, &b, &[Figure::Percentile(50.0)], 0.95)[0].differs);
        }
        assert!(alarms <= 25, "{alarms} of 200 pairs differ");
    }

    #[test]
    fn samples_without_figures() {
        let none = sample(50, 10, 5, 1, 5);
        let some = sample(50, 10, 5, 0, 6);
        let c = compare(&some, &none, &[Figure::Percentile(50.0)], 0.95)[0];
        assert_eq!((c.b.value, c.ratio), (None, None));
        assert_eq!(c.ratio_interval.lo, None, "B has no figure in any resample");
        let c = compare(&none, &some, &[Figure::Percentile(50.0)], 0.95)[0];
        assert_eq!(
            c.ratio_interval.hi,
            Some(0.0),
            "A never has a figure: B / A is 0"
        );
        assert!(c.differs, "B − A is −∞ in every resample");
    }

    #[test]
    fn figures_read_as_written() {
        assert_eq!("p99".parse::<Figure>().unwrap(), Figure::Percentile(99.0));
        assert_eq!("p12.5".parse::<Figure>().unwrap().name(), "p12.5");
        assert_eq!("iqm".parse::<Figure>().unwrap(), Figure::Iqm);
        for bad in ["99", "p101", "median", "p"] {
            let message = bad.parse::<Figure>().unwrap_err().to_string();
            assert!(
                message.contains("statistics") && message.contains("p99"),
                "{message}"
            );
        }
    }
}
