//! Learning curves (SPEC §5): per episode, statistics of the episode's length over sessions.
//!
//! [`CurveAccumulator`] keeps, per episode, a histogram of episode lengths — one bin per
//! length up to [`EXACT_STEPS`], so quantiles over sessions are exact there, then log-spaced
//! bins whose quantiles are within [`CURVE_RELATIVE_ERROR`], so its memory does not grow with
//! `max_steps` — and the exact sum, minimum and maximum of the lengths and sums of feedback
//! and instructions; accumulators add up exactly, in any order. Their memory enters the
//! estimate of [`crate::engine::memory`].

use super::EpisodeRecord;

/// Episode lengths up to here have a histogram bin each, so the curves are exact for them.
/// Every shipped sweep has `max_steps` = 1000, below it.
pub const EXACT_STEPS: u32 = 1024;

/// Above [`EXACT_STEPS`], every doubling of the length is split into `2^SUB_BITS` bins of
/// equal width.
const SUB_BITS: u32 = 6;

const EXACT_BITS: u32 = EXACT_STEPS.ilog2();

// The first doubling above the exact bins starts right at them, and is wide enough to split.
const _: () = assert!(EXACT_STEPS.is_power_of_two() && EXACT_BITS >= SUB_BITS);

/// A bound on the relative error of a curve quantile that involves lengths above
/// [`EXACT_STEPS`]: a bin of the doubling `[2^e, 2^(e+1))` is `2^(e−SUB_BITS)` lengths wide,
/// and its representative lies within half that of any length in it, so less than
/// `2^−(SUB_BITS+1)` of the length.
pub const CURVE_RELATIVE_ERROR: f64 = 1.0 / (1u32 << (SUB_BITS + 1)) as f64;

/// The bin that counts an episode of `steps` steps.
fn bin_of(steps: u32) -> usize {
    if steps <= EXACT_STEPS {
        return steps as usize;
    }
    let doubling = steps.ilog2();
    let sub = (steps >> (doubling - SUB_BITS)) & ((1 << SUB_BITS) - 1);
    (EXACT_STEPS + 1 + ((doubling - EXACT_BITS) << SUB_BITS) + sub) as usize
}

/// The lengths bin `bin` counts: `lo..=hi`.
fn bin_range(bin: usize) -> (u32, u32) {
    let bin = bin as u32;
    if bin <= EXACT_STEPS {
        return (bin, bin);
    }
    let k = bin - EXACT_STEPS - 1;
    let doubling = EXACT_BITS + (k >> SUB_BITS);
    let width = 1u32 << (doubling - SUB_BITS);
    let lo = (1u32 << doubling) + (k & ((1 << SUB_BITS) - 1)) * width;
    // The doubling's first bin would start at `EXACT_STEPS`, which has its own bin.
    (lo.max(EXACT_STEPS + 1), lo + (width - 1))
}

/// How many bins an episode's histogram needs for lengths up to `max_steps`: `max_steps + 1`
/// up to [`EXACT_STEPS`], then 64 per doubling (2370 for the largest valid `max_steps`).
fn bins(max_steps: u32) -> usize {
    bin_of(max_steps) + 1
}

/// Per-episode learning-curve sums over sessions.
///
/// Each episode has a histogram of its lengths over sessions: one bin per length up to
/// [`EXACT_STEPS`], then log-spaced bins, 64 per doubling of the length. So an accumulator
/// takes `episodes × bins` counts whatever `max_steps` is (at most 2370 bins; 1443 for
/// `max_steps` = 100 000, where one bin per length would take 100 001), and a configuration
/// with `max_steps ≤ EXACT_STEPS` has one bin per length and exact curves, the same bits as
/// when every length up to `max_steps` had its bin. The exact sum, minimum and maximum of
/// each episode's lengths are kept beside the histogram, so `min`, `max` and `mean` are
/// always exact.
///
/// Why these bins: log-spaced bins bound the *relative* error of a quantile, what a learning
/// curve on a log axis shows, and fixed bins add up to the same bits in any order. A
/// rank-error sketch (KLL, t-digest) bounds the error in rank rather than in steps, and its
/// merges depend on their order; a relative-error sketch (DDSketch) is these bins by another
/// name, and a crate for it would not keep the small lengths exact.
///
/// Everything in it is a sum, a minimum or a maximum of integers, so merging is exact and the
/// order of merging never changes a bit.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveAccumulator {
    /// `counts[episode][bin]`: how many sessions took a length of `bin` in `episode`. A row
    /// ends at its longest length's bin, so an accumulator holds and touches only the bins
    /// its lengths reached — a few hundred bytes an episode where most episodes are short —
    /// and merging adds only those; the histogram is still one of [`bins`] bins an episode.
    counts: Vec<Vec<u32>>,
    /// [`bins`] of the `max_steps` it was made for.
    bins: usize,
    /// Per episode over sessions.
    sums: Vec<EpisodeSums>,
}

/// One episode's exact figures over sessions: kept side by side, so that counting an episode
/// touches one entry.
#[derive(Clone, Copy, Debug, PartialEq)]
struct EpisodeSums {
    /// The sum of the lengths.
    steps: u64,
    feedback: u64,
    instructions: u64,
    /// The shortest and the longest length.
    min: u32,
    max: u32,
}

impl EpisodeSums {
    const EMPTY: EpisodeSums = EpisodeSums {
        steps: 0,
        feedback: 0,
        instructions: 0,
        min: u32::MAX,
        max: 0,
    };

    fn merge(&mut self, other: &EpisodeSums) {
        self.steps += other.steps;
        self.feedback += other.feedback;
        self.instructions += other.instructions;
        self.min = self.min.min(other.min);
        self.max = self.max.max(other.max);
    }
}

impl CurveAccumulator {
    pub fn new(episodes: u32, max_steps: u32) -> Self {
        let episodes = episodes as usize;
        CurveAccumulator {
            counts: vec![Vec::new(); episodes],
            bins: bins(max_steps),
            sums: vec![EpisodeSums::EMPTY; episodes],
        }
    }

    /// The most bytes an accumulator takes, for memory estimates: every episode's row grown
    /// to `max_steps`'s bin (rows grow to their exact length), with its vector's header and
    /// the allocator's bookkeeping.
    pub fn footprint(episodes: u32, max_steps: u32) -> u64 {
        use std::mem::size_of;
        // glibc's malloc rounds a block up to 16 bytes and keeps 8 beside it.
        const ALLOCATION_OVERHEAD: usize = 32;
        let per_episode = bins(max_steps) * size_of::<u32>()
            + size_of::<Vec<u32>>()
            + ALLOCATION_OVERHEAD
            + size_of::<EpisodeSums>();
        (size_of::<CurveAccumulator>() + episodes as usize * per_episode) as u64
    }

    /// Counts one episode of `record.steps ≤ max_steps` steps.
    #[inline]
    pub fn push(&mut self, episode: u32, record: &EpisodeRecord) {
        let e = episode as usize;
        let bin = bin_of(record.steps);
        match self.counts[e].get_mut(bin) {
            Some(count) => *count += 1,
            None => self.grow(e, bin),
        }
        self.sums[e].merge(&EpisodeSums {
            steps: u64::from(record.steps),
            feedback: u64::from(record.feedback),
            instructions: u64::from(record.instructions),
            min: record.steps,
            max: record.steps,
        });
    }

    /// Counts a length longer than any episode `e` had so far: its row grows to `bin`. Out
    /// of line, so that the common case of [`CurveAccumulator::push`] stays a load and an add
    /// in the engines' step.
    #[cold]
    #[inline(never)]
    fn grow(&mut self, e: usize, bin: usize) {
        let row = &mut self.counts[e];
        row.reserve_exact(bin + 1 - row.len());
        row.resize(bin + 1, 0);
        row[bin] = 1;
    }

    /// Adds another accumulator's counts (the order of merging does not matter).
    ///
    /// # Panics
    /// When `other` was made for other `episodes` or `max_steps`.
    pub fn merge(&mut self, other: &CurveAccumulator) {
        assert!(self.same_shape(other), "curves of different shapes");
        for (row, theirs) in self.counts.iter_mut().zip(&other.counts) {
            if theirs.len() > row.len() {
                row.reserve_exact(theirs.len() - row.len());
                row.resize(theirs.len(), 0);
            }
            for (count, &c) in row.iter_mut().zip(theirs) {
                *count += c;
            }
        }
        for (a, b) in self.sums.iter_mut().zip(&other.sums) {
            a.merge(b);
        }
    }

    /// The accumulator as text, exactly: a line `episodes bins`, then per episode its sums
    /// (`steps feedback instructions min max`) and its non-empty bins as `bin:count`. A part
    /// of a configuration's sessions keeps it in its curves file, so that the parts' curves
    /// merge into the whole run's, bit for bit ([`CurveAccumulator::decode`], then
    /// [`CurveAccumulator::merge`]).
    pub fn encode(&self) -> String {
        use std::fmt::Write as _;
        let mut out = format!("{} {}\n", self.counts.len(), self.bins);
        for (row, sums) in self.counts.iter().zip(&self.sums) {
            let _ = write!(
                out,
                "{} {} {} {} {}",
                sums.steps, sums.feedback, sums.instructions, sums.min, sums.max
            );
            for (bin, &count) in row.iter().enumerate().filter(|(_, &c)| c > 0) {
                let _ = write!(out, " {bin}:{count}");
            }
            out.push('\n');
        }
        out
    }

    /// Reads [`CurveAccumulator::encode`]'s text; `None` when it is not such text.
    pub fn decode(text: &str) -> Option<CurveAccumulator> {
        let mut lines = text.lines();
        let mut shape = lines.next()?.split(' ');
        let episodes: usize = shape.next()?.parse().ok()?;
        let bins: usize = shape.next()?.parse().ok()?;
        let mut counts = vec![Vec::<u32>::new(); episodes];
        let mut sums = Vec::with_capacity(episodes);
        for row in counts.iter_mut() {
            let mut words = lines.next()?.split(' ');
            let mut next = || words.next();
            sums.push(EpisodeSums {
                steps: next()?.parse().ok()?,
                feedback: next()?.parse().ok()?,
                instructions: next()?.parse().ok()?,
                min: next()?.parse().ok()?,
                max: next()?.parse().ok()?,
            });
            for word in words {
                let (bin, count) = word.split_once(':')?;
                let bin: usize = bin.parse().ok()?;
                let count: u32 = count.parse().ok()?;
                if bin >= bins {
                    return None;
                }
                if count > 0 && bin >= row.len() {
                    row.resize(bin + 1, 0);
                }
                if let Some(slot) = row.get_mut(bin) {
                    *slot = count;
                }
            }
        }
        lines
            .next()
            .is_none()
            .then_some(CurveAccumulator { counts, bins, sums })
    }

    /// Whether `other` was made for the same episodes and `max_steps`, so that it merges.
    pub fn same_shape(&self, other: &CurveAccumulator) -> bool {
        (self.counts.len(), self.bins) == (other.counts.len(), other.bins)
    }

    /// The learning curves over the sessions that were accumulated.
    ///
    /// `min`, `max` and `mean` are exact. A percentile is numpy's linear interpolation
    /// between two order statistics; an order statistic is exact when it is at most
    /// [`EXACT_STEPS`] or is the minimum or the maximum, and otherwise is the midpoint of
    /// what its bin and the episode's `[min, max]` both hold — within
    /// [`CURVE_RELATIVE_ERROR`] of the true value, and so is the interpolated percentile.
    pub fn curves(&self) -> Vec<CurvePoint> {
        self.counts
            .iter()
            .enumerate()
            .map(|(e, counts)| {
                let n: u64 = counts.iter().map(|&c| u64::from(c)).sum();
                let per = |x: u64| if n == 0 { 0.0 } else { x as f64 / n as f64 };
                let sums = &self.sums[e];
                let episode = Lengths {
                    counts,
                    n,
                    min: sums.min,
                    max: sums.max,
                };
                CurvePoint {
                    episode: e as u32,
                    sessions: n,
                    min: episode.quantile(0.0),
                    p10: episode.quantile(10.0),
                    median: episode.quantile(50.0),
                    p90: episode.quantile(90.0),
                    max: episode.quantile(100.0),
                    mean: per(sums.steps),
                    mean_feedback: per(sums.feedback),
                    mean_instructions: per(sums.instructions),
                }
            })
            .collect()
    }
}

/// One episode's lengths over sessions, as [`CurveAccumulator`] keeps them.
struct Lengths<'a> {
    counts: &'a [u32],
    n: u64,
    min: u32,
    max: u32,
}

impl Lengths<'_> {
    /// The `q`-th percentile, as [`percentile`] computes it from the sorted lengths; `NaN`
    /// for no lengths.
    fn quantile(&self, q: f64) -> f64 {
        let n = self.n;
        if n == 0 {
            return f64::NAN;
        }
        let pos = q / 100.0 * (n - 1) as f64;
        let lo = pos.floor() as u64;
        let frac = pos - lo as f64;
        let a = self.nth(lo);
        if frac == 0.0 {
            a
        } else {
            a + (self.nth((lo + 1).min(n - 1)) - a) * frac
        }
    }

    /// The `k`-th shortest length (0-based), or its bin's representative.
    fn nth(&self, k: u64) -> f64 {
        if k == 0 {
            return f64::from(self.min);
        }
        if k + 1 == self.n {
            return f64::from(self.max);
        }
        let mut seen = 0u64;
        for (bin, &c) in self.counts.iter().enumerate() {
            seen += u64::from(c);
            if seen > k {
                // The length is in the bin and in [min, max]: the middle of both is closest.
                let (lo, hi) = bin_range(bin);
                let (lo, hi) = (lo.max(self.min), hi.min(self.max));
                return (f64::from(lo) + f64::from(hi)) / 2.0;
            }
        }
        f64::from(self.max)
    }
}

/// One episode of the learning curves: statistics of the episode's steps over sessions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurvePoint {
    pub episode: u32,
    pub sessions: u64,
    pub min: f64,
    pub p10: f64,
    pub median: f64,
    pub p90: f64,
    pub max: f64,
    pub mean: f64,
    pub mean_feedback: f64,
    pub mean_instructions: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::MAX_SESSION_STEPS;
    use crate::domain::Outcome;
    use crate::measure::percentile;
    use crate::rng::Stream;

    fn one_episode(max_steps: u32, lengths: &[u32]) -> CurveAccumulator {
        let mut curves = CurveAccumulator::new(1, max_steps);
        for &steps in lengths {
            curves.push(0, &record(steps));
        }
        curves
    }

    fn record(steps: u32) -> EpisodeRecord {
        EpisodeRecord {
            steps,
            outcome: Outcome::Goal,
            feedback: steps % 3,
            instructions: steps % 5,
            return_: None,
        }
    }

    /// The curve's figures next to the same figures from the sorted lengths.
    fn figures(point: &CurvePoint) -> [f64; 5] {
        [point.min, point.p10, point.median, point.p90, point.max]
    }

    fn sorted_figures(lengths: &[u32]) -> [f64; 5] {
        let mut sorted: Vec<u64> = lengths.iter().map(|&s| u64::from(s)).collect();
        sorted.sort_unstable();
        [0.0, 10.0, 50.0, 90.0, 100.0].map(|q| percentile(&sorted, q).unwrap())
    }

    fn exact_mean(lengths: &[u32]) -> f64 {
        lengths.iter().map(|&s| u64::from(s)).sum::<u64>() as f64 / lengths.len() as f64
    }

    /// `n` lengths from 1 to `top`, spread evenly on a log scale (fixed seed).
    fn log_spread(n: usize, top: u32, seed: u32) -> Vec<u32> {
        let mut stream = Stream::for_session(0x5eed, seed);
        (0..n)
            .map(|_| {
                let u = (stream.draw() >> 11) as f64 / (1u64 << 53) as f64;
                (f64::from(top).powf(u).round() as u32).clamp(1, top)
            })
            .collect()
    }

    /// A part's accumulator survives its text exactly, and parts decoded and merged give
    /// the whole's curves; text of another form is refused.
    #[test]
    fn encoded_accumulators_merge_into_the_whole() {
        let lengths = log_spread(300, 40_000, 3);
        let whole = one_episode(50_000, &lengths);
        let mut merged = CurveAccumulator::new(1, 50_000);
        for part in lengths.chunks(70) {
            let text = one_episode(50_000, part).encode();
            let decoded = CurveAccumulator::decode(&text).unwrap();
            assert_eq!(decoded, one_episode(50_000, part));
            assert!(merged.same_shape(&decoded));
            merged.merge(&decoded);
        }
        assert_eq!(merged, whole);
        assert_eq!(merged.curves(), whole.curves());
        let text = whole.encode();
        for bad in [&text[..text.len() - 2], "1 2\n0 0 0 0 0 5:1\n", "x", ""] {
            assert!(CurveAccumulator::decode(bad).is_none(), "{bad:?}");
        }
    }

    #[test]
    fn bins_cover_every_length_once_and_grow_with_the_log_of_max_steps() {
        assert_eq!(bins(1), 2);
        assert_eq!(bins(1000), 1001);
        assert_eq!(bins(EXACT_STEPS), EXACT_STEPS as usize + 1);
        assert_eq!(bins(100_000), 1443);
        assert_eq!(bins(MAX_SESSION_STEPS as u32), 2370);
        let last = bins(MAX_SESSION_STEPS as u32);
        for bin in 0..last {
            let (lo, hi) = bin_range(bin);
            assert!(lo <= hi, "bin {bin}");
            assert_eq!((bin_of(lo), bin_of(hi)), (bin, bin), "bin {bin}");
            if bin > 0 {
                assert_eq!(bin_range(bin - 1).1 + 1, lo, "bins {} and {bin}", bin - 1);
            }
            let half_width = f64::from(hi - lo) / 2.0;
            assert!(
                half_width <= CURVE_RELATIVE_ERROR * f64::from(lo),
                "bin {bin}"
            );
        }
        for steps in 0..=EXACT_STEPS {
            assert_eq!(bin_range(bin_of(steps)), (steps, steps));
        }
    }

    #[test]
    fn curves_equal_sorted_quantiles_up_to_the_exact_bound() {
        let edges = [1, 1, 2, 4, 1000, 1023, 1024, 1024];
        for (max_steps, lengths) in [
            (1000, log_spread(1000, 1000, 1)),
            (1024, log_spread(999, 1024, 2)),
            (1024, edges.to_vec()),
            // A larger max_steps adds bins, but lengths that fit the exact ones stay exact.
            (100_000, log_spread(1001, 1024, 3)),
            (100_000, vec![7]),
            (1000, vec![4, 4, 5, 9, 4, 12, 7, 4, 5, 30, 6]),
        ] {
            let point = one_episode(max_steps, &lengths).curves()[0];
            assert_eq!(figures(&point), sorted_figures(&lengths), "{lengths:?}");
            assert_eq!(point.mean, exact_mean(&lengths));
            assert_eq!(point.sessions, lengths.len() as u64);
        }
    }

    #[test]
    fn curves_above_the_exact_bound_are_within_the_stated_error() {
        // Lengths at and around bin edges: the first bucketed length, both ends of the first
        // bins, powers of two and their neighbours, and the largest valid length.
        let mut edges = vec![1025, 1039, 1040, 1041, 1055, 1056, 2047, 2048, 2049];
        for doubling in 12..31 {
            let p = 1u32 << doubling;
            edges.extend([
                p - 1,
                p,
                p + 1,
                p + (p >> SUB_BITS) - 1,
                p + (p >> SUB_BITS),
            ]);
        }
        edges.push(MAX_SESSION_STEPS as u32);
        let top = MAX_SESSION_STEPS as u32;
        let mut mixed = log_spread(700, 100_000, 4);
        mixed.extend(&edges);
        for (max_steps, lengths) in [
            (top, edges.clone()),
            (top, mixed),
            (100_000, log_spread(1000, 100_000, 5)),
            (100_000, vec![1030, 1031]),
            (100_000, vec![70_000; 3]),
            (100_000, vec![5, 1030, 1031, 1032, 90_000]),
        ] {
            let point = one_episode(max_steps, &lengths).curves()[0];
            let exact = sorted_figures(&lengths);
            for (got, want) in figures(&point).into_iter().zip(exact) {
                assert!(
                    (got - want).abs() <= CURVE_RELATIVE_ERROR * want,
                    "{got} vs {want} in {lengths:?}"
                );
            }
            assert_eq!((point.min, point.max), (exact[0], exact[4]));
            assert_eq!(point.mean, exact_mean(&lengths));
        }
    }

    #[test]
    fn merging_is_exact_in_any_order() {
        let lengths = [
            log_spread(300, 100_000, 6),
            log_spread(200, 2000, 7),
            log_spread(100, 900, 8),
        ];
        let episodes = 3;
        // Episode e of part p holds a rotation of the part's lengths, so parts differ per
        // episode.
        let part = |p: usize| {
            let mut curves = CurveAccumulator::new(episodes, 100_000);
            for e in 0..episodes {
                for (i, &steps) in lengths[p].iter().enumerate() {
                    let rotated = lengths[p][(i + e as usize) % lengths[p].len()];
                    curves.push(e, &record(if i % 2 == 0 { steps } else { rotated }));
                }
            }
            curves
        };
        let mut whole = CurveAccumulator::new(episodes, 100_000);
        for p in 0..3 {
            whole.merge(&part(p));
        }
        for order in [[2, 0, 1], [1, 2, 0], [0, 2, 1]] {
            let mut merged = part(order[0]);
            merged.merge(&part(order[1]));
            merged.merge(&part(order[2]));
            assert_eq!(merged, whole, "order {order:?}");
        }
        // Merging two halves equals pushing everything into one accumulator.
        let mut direct = part(0);
        let (mut second, third) = (part(1), part(2));
        second.merge(&third);
        direct.merge(&second);
        assert_eq!(direct.curves(), whole.curves());
        let all: Vec<u32> = lengths.concat();
        let mut single = CurveAccumulator::new(1, 100_000);
        let mut halves = [
            CurveAccumulator::new(1, 100_000),
            CurveAccumulator::new(1, 100_000),
        ];
        for (i, &steps) in all.iter().enumerate() {
            single.push(0, &record(steps));
            halves[i % 2].push(0, &record(steps));
        }
        let [mut a, b] = halves;
        a.merge(&b);
        assert_eq!(a, single);
        assert_eq!(a.curves()[0].mean, exact_mean(&all));
    }

    #[test]
    fn footprint_does_not_grow_with_max_steps_beyond_a_few_bins_per_doubling() {
        let small = CurveAccumulator::footprint(1000, 1000);
        let large = CurveAccumulator::footprint(1000, 100_000);
        let largest = CurveAccumulator::footprint(1000, MAX_SESSION_STEPS as u32);
        assert!(small > 1000 * 1001 * 4);
        assert!(large < 2 * small, "{large} vs {small}");
        assert!(largest < 3 * small, "{largest} vs {small}");
        assert_eq!(
            CurveAccumulator::footprint(2000, 1000) - small,
            small - CurveAccumulator::footprint(0, 1000)
        );
    }
}
