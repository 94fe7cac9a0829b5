//! The Shaping Component (SPEC §4.4): which model acts, and how an action is drawn.
//!
//! The confidence of a policy at `x` is `κ(x) = top1(π(x,·)) − top2(π(x,·))` with
//! `π = softmax(p)`. It is computed as `(1 − e^(p₂−p₁)) / Σ e^(p_a−p₁)`, where `p₁ ≥ p₂` are
//! the two largest preferences: every exponent is ≤ 0 and the sum is ≥ 1, so it cannot
//! overflow or become NaN however large the preferences grow.
//!
//! # The weighted mixture (`contingency = weighted`, SPEC §9.2; extends §4.4)
//!
//! In a state where several signals were seen, the Instruction Model's policy at `s_t` is the
//! mixture `π_mix(a) = Σ_i w_i·π_I(i,a)` of the signals' policies, `w_i` their weights
//! ([`crate::learner::contingency::credit`]) and `π_I(i,·) = softmax(p_I(i,·))`
//! ([`mixture`]). `κ_IM` is `top1(π_mix) − top2(π_mix)` (0 when tied, [`gap`]) and its greedy
//! candidates are the actions holding `π_mix`'s largest entry; `arbitrate` and `im-only`
//! then decide as SPEC §4.4 says, with that `κ_IM`, and so does protocol `ask`'s decision
//! confidence ([`decision_confidence`]). A state whose counts are all `i*(s)`'s is read as
//! SPEC §4.4 reads it — `κ_IM(i*(s))` and `p_I(i*(s),·)`'s candidates — not through the
//! mixture, whose rounding could differ.

use crate::lane::{exp, Lane};
use crate::rng::{below, chance, Stream};

/// `κ` of the policy whose preferences are `prefs` (one lane vector per action).
#[inline(always)]
pub fn confidence<L: Lane>(prefs: &[L]) -> L {
    let mut top1 = prefs[0];
    let mut top2 = L::splat(f32::NEG_INFINITY);
    for &x in &prefs[1..] {
        top2 = L::select(x.gt(top1), top1, top2.max(x));
        top1 = top1.max(x);
    }
    // `e^(p₂−p₁)` is the sum's term for any action holding `p₂`: the same bits, one
    // exponential fewer.
    let mut sum = L::splat(0.0);
    let mut second = L::splat(0.0);
    for &x in prefs {
        let term = exp(x - top1);
        sum = sum + term;
        second = L::select(x.eq(top2), term, second);
    }
    (L::splat(1.0) - second) / sum
}

/// The two largest preferences as [`confidence`] finds them, and whether they are the whole
/// story of its `κ`: the row holds no NaN and its largest value is finite.
#[inline(always)]
fn tops<L: Lane>(prefs: &[L]) -> (L, L, L::Mask) {
    let mut top1 = prefs[0];
    let mut top2 = L::splat(f32::NEG_INFINITY);
    let mut ordered = prefs[0].eq(prefs[0]);
    for &x in &prefs[1..] {
        top2 = L::select(x.gt(top1), top1, top2.max(x));
        top1 = top1.max(x);
        ordered = ordered & x.eq(x);
    }
    let finite = top1.lt(L::splat(f32::INFINITY)) & top1.gt(L::splat(f32::NEG_INFINITY));
    (top1, top2, ordered & finite)
}

/// [`instruction_model_acts`] under `arbitrate`, in the lanes where one of the two policies
/// has its largest preference held twice: there the rule needs one exponential instead of
/// [`confidence`]'s 2·|A|. Returns `(known, acts)`: `acts` is the rule's outcome in the lanes
/// of `known` (where a signal is shown), and means nothing elsewhere.
///
/// Why it is the rule's outcome, bit for bit. In a row with no NaN whose largest value `p₁`
/// is finite, every exponent of [`confidence`] is `x − p₁ ∈ [−∞, 0]`, so every term is in
/// `[e^−87, 1]` and the sum is positive and finite; `p₂` is one of the row's values, so
/// the term it selects is `e^(p₂−p₁)`, computed from the same operands. When such a row
/// holds `p₁` twice, `p₂ = p₁`, the term is `e^0 = 1` exactly and `κ = (1 − 1)/Σ = +0`. So
/// with `κ_task = +0` the instruction model acts iff `κ_IM > 0`, iff `e^(p₂−p₁) < 1` for its
/// row (`1 − e` is then at least 2^−24 and the quotient is no smaller than 2^−28, never
/// rounded to 0); with `κ_IM = +0`, iff `κ_task < 0`, iff `e^(p₂−p₁) > 1` for the task's
/// row; with both `+0`, never.
#[inline(always)]
pub fn instruction_model_acts_at_ties<L: Lane>(task: &[L], signal: &[L]) -> (L::Mask, L::Mask) {
    let (t1, t2, t_whole) = tops(task);
    let (i1, i2, i_whole) = tops(signal);
    let task_zero = t_whole & t2.eq(t1);
    let im_zero = i_whole & i2.eq(i1);
    let known = (task_zero & i_whole) | (im_zero & t_whole);
    // The other policy's `e^(p₂−p₁)`: the instruction model's where the task's κ is 0.
    let e = exp(L::select(task_zero, i2 - i1, t2 - t1));
    let one = L::splat(1.0);
    let acts = (task_zero & !im_zero & e.lt(one)) | (im_zero & !task_zero & e.gt(one));
    (known, acts)
}

/// `N = 1 − e^(p₂−p₁)`, the numerator of [`confidence`]'s `κ` (the same operations, so the
/// same bits), and bounds `low ≤ S ≤ high` on the true sum of its terms `e^d`, `d = x − p₁`,
/// from one exponential. With `d̂ = max(d, −1)`, each term is at least `1 + d̂` and at most
/// `1 + d̂ + d̂²/2` (Taylor's remainders for `d ≥ −1`; `0` and `1/2 > e^−1` below), so
/// `|A| + Σd̂ ≤ S ≤ |A| + Σd̂ + Σd̂²/2`; and the terms of `p₁` and `p₂` are `1` and
/// `E = e^(p₂−p₁)`, every other term at most `E`, so `1 + E ≤ S ≤ 1 + (|A| − 1)·E`. In a row
/// with a NaN, or whose largest value is infinite, some `d` is NaN, and so are both bounds.
#[inline(always)]
fn numerator_and_sum<L: Lane>(prefs: &[L]) -> (L, L, L) {
    // The row's own test of NaN and infinity is in its bounds (below).
    let (top1, top2, _) = tops(prefs);
    let one = L::splat(1.0);
    let second = exp(top2 - top1);
    let mut sum = L::splat(0.0);
    let mut squares = L::splat(0.0);
    for &x in prefs {
        // `max` keeps its second operand's NaN.
        let d = L::splat(-1.0).max(x - top1);
        sum = sum + d;
        squares = squares + d * d;
    }
    let actions = L::splat(prefs.len() as f32);
    let others = L::splat((prefs.len() - 1) as f32);
    let line = actions + sum;
    // In this order, so that a NaN bound stays NaN.
    let low = (one + second).max(line);
    let high = (one + others * second).min(line + squares * L::splat(0.5));
    (one - second, low, high)
}

/// [`instruction_model_acts`] under `arbitrate`, decided from bounds on the two confidences
/// that need one exponential per policy instead of [`confidence`]'s |A|. Returns
/// `(known, acts)`: `acts` is the rule's outcome (where a signal is shown) in the lanes of
/// `known`, and means nothing elsewhere; a lane whose two confidences are too
/// close for the bounds to tell apart (or whose rows hold NaN or an infinite largest value)
/// is not in `known`.
///
/// Why it is the rule's outcome, bit for bit. In a row with no NaN whose largest value `p₁`
/// is finite, [`confidence`] computes `κ = fl(N / S)`, with `N = fl(1 − E)`, `E = e^(p₂−p₁)`
/// (its selected term, see [`instruction_model_acts_at_ties`]), and `S` the rounded sum of the |A| terms
/// `exp(x − p₁)`, the term of `p₁` being `e^0 = 1` exactly. [`exp`] is within `c = 5·10^−7` of `e^d` relatively and at most 1 on all of
/// `[−87, 0]`, and clamps below (checked for every `f32` there,
/// `exp_error_everywhere_on_the_clamped_axis`), so `N ≥ 0`, and `S` lies within
/// [`numerator_and_sum`]'s bounds up to a factor `1 ± 2^−14`, which covers `c`, the rounding
/// of `S`, and that of the bounds' sums (at most `(2|A|² + 4|A|)·2^−24` of `S ≥ 1`, the
/// summands being in `[−1, 1]`). So `κ_task < κ_IM` surely (the instruction model acts) when
/// `N_task·high_IM·F < N_IM·low_task`, and surely not when `N_IM·high_task·F ≤
/// N_task·low_IM`, with `F = 1 + 2^−10`, which covers that factor and the products'
/// roundings; the products are of values in `[0, 1]` and `[1, |A|]`, so they neither
/// overflow nor round a positive value to 0. A lane where a `κ` is `+0` (`E = 1`: its
/// largest value held twice) is decided exactly: `N = 0` makes one side 0, as the rule's
/// `+0 < κ` holds iff `κ > 0` (`N ≥ 2^−24` makes `κ ≥ 2^−28`, never rounded to 0), and two
/// zeros keep the task model. A row with a NaN or an infinite largest value has NaN bounds,
/// so both comparisons are false there: not known.
///
/// PERF: in maze RL+PU the rows where the models disagree are mostly nearly flat (`κ`
/// about 10^−4, early in a session), where the bounds are tight to `d²`: they decide all
/// but some 0.03 % of the disagreeing lanes (`benches/instructions.sh`).
#[inline(always)]
pub fn instruction_model_acts_bounded<L: Lane>(task: &[L], signal: &[L]) -> (L::Mask, L::Mask) {
    let (n_task, low_task, high_task) = numerator_and_sum(task);
    let (n_im, low_im, high_im) = numerator_and_sum(signal);
    let margin = L::splat(1.0 + 1.0 / 1024.0);
    let acts = (n_task * high_im * margin).lt(n_im * low_task);
    let keeps = (n_task * low_im).ge(n_im * high_task * margin);
    (acts | keeps, acts)
}

/// `top1 − top2` of `values` (0 when the largest is held twice).
#[inline(always)]
pub fn gap<L: Lane>(values: &[L]) -> L {
    let mut top1 = values[0];
    let mut top2 = L::splat(f32::NEG_INFINITY);
    for &x in &values[1..] {
        top2 = L::select(x.gt(top1), top1, top2.max(x));
        top1 = top1.max(x);
    }
    top1 - top2
}

/// `π = softmax(prefs)` into `out`, as `e^(p_a−p₁) / Σ e^(p_b−p₁)`: the exponents are ≤ 0,
/// as in [`confidence`].
#[inline(always)]
pub fn policy<L: Lane>(prefs: &[L], out: &mut [L]) {
    let top = greedy_value(prefs);
    let mut sum = L::splat(0.0);
    for (o, &x) in out.iter_mut().zip(prefs) {
        *o = exp(x - top);
        sum = sum + *o;
    }
    for o in out.iter_mut() {
        *o = *o / sum;
    }
}

/// Adds `weight·softmax(prefs)` to `mix`, action by action: one signal's share of the
/// weighted mixture.
#[inline(always)]
pub fn mixture<L: Lane>(mix: &mut [L], prefs: &[L], weight: L) {
    let mut pi = [L::splat(0.0); crate::domain::MAX_ACTIONS];
    let pi = &mut pi[..prefs.len()];
    policy(prefs, pi);
    for (m, &p) in mix.iter_mut().zip(pi.iter()) {
        *m = *m + weight * p;
    }
}

/// Whether the Instruction Model acts: under `arbitrate` when a signal is shown and the task
/// model is less confident than the instruction model, under `im-only` whenever a signal is
/// shown.
#[inline(always)]
pub fn instruction_model_acts<L: Lane>(
    im_only: bool,
    shown: L::Mask,
    kappa_task: L,
    kappa_im: L,
) -> L::Mask {
    if im_only {
        shown
    } else {
        shown & kappa_task.lt(kappa_im)
    }
}

/// The decision confidence: `κ` of the policy that acts — the instruction model's where
/// [`instruction_model_acts`] says it acts, else the task model's. What a learner under
/// protocol `ask` compares with its threshold ([`crate::teacher`]).
#[inline(always)]
pub fn decision_confidence<L: Lane>(
    im_only: bool,
    shown: L::Mask,
    kappa_task: L,
    kappa_im: L,
) -> L {
    L::select(
        instruction_model_acts(im_only, shown, kappa_task, kappa_im),
        kappa_im,
        kappa_task,
    )
}

/// The largest preference, whose holders are the greedy candidates.
#[inline(always)]
pub fn greedy_value<L: Lane>(prefs: &[L]) -> L {
    prefs[1..].iter().fold(prefs[0], |best, &x| best.max(x))
}

/// The greedy candidates as action bits: bit `a` of a lane's value is set when `prefs[a]`
/// equals `best` in that lane. The bits are summed as floats (distinct powers of two below
/// 2^8 add exactly), so the whole computation stays in lanes.
#[inline(always)]
pub fn candidates<L: Lane>(prefs: &[L], best: L) -> L {
    let mut bits = L::splat(0.0);
    for (a, &x) in prefs.iter().enumerate() {
        bits = bits + L::masked(x.eq(best), L::splat((1u32 << a) as f32));
    }
    bits
}

/// Draws the action from a policy whose greedy candidates are the set bits of `ties`: with
/// probability `epsilon` a uniform action, otherwise a uniform candidate. One draw decides
/// both, and no draw is made when neither is random.
///
/// A policy with no candidate among the `n_actions` (its preferences are NaN, which only a
/// diverged session's are) has every action as a candidate. So the action is always below
/// `n_actions`, which the engines' unchecked table reads rely on.
#[inline(always)]
pub fn choose_action(ties: u32, n_actions: u32, epsilon: f64, stream: &mut Stream) -> u8 {
    let candidates = ties.count_ones();
    if epsilon <= 0.0 && candidates == 1 {
        return ties.trailing_zeros() as u8;
    }
    let draw = stream.draw();
    // PERF: the no-candidate case is tested here, off the path of a single greedy
    // candidate that most steps take (`benches/instructions.sh`).
    if candidates == 0 || chance(draw, epsilon) {
        return below(draw, n_actions) as u8;
    }
    let mut rest = ties;
    for _ in 0..below(draw, candidates) {
        rest &= rest - 1;
    }
    rest.trailing_zeros() as u8
}

/// ε at session step `t`: `max(0, ε0 − decay·t)`.
#[inline(always)]
pub fn epsilon_at(epsilon0: f64, decay: f64, t: u64) -> f64 {
    (epsilon0 - decay * t as f64).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn confidence_is_top1_minus_top2() {
        let prefs = [0.3f32, -1.0, 1.2, 0.5];
        let z: f32 = prefs.iter().map(|p| p.exp()).sum();
        let want = (1.2f32.exp() - 0.5f32.exp()) / z;
        assert!((confidence(&prefs) - want).abs() < 1e-6);
    }

    #[test]
    fn confidence_ties_are_zero_and_huge_preferences_are_finite() {
        assert_eq!(confidence(&[0.0f32; 8]), 0.0);
        assert_eq!(confidence(&[2.0f32, 5.0, 5.0, 1.0]), 0.0);
        let kappa = confidence(&[1.0e30f32, -1.0e30, 3.0e29, 0.0]);
        assert!(kappa.is_finite() && (kappa - 1.0).abs() < 1e-6, "{kappa}");
        let kappa = confidence(&[f32::MAX, f32::MAX * 0.5, -f32::MAX, 0.0]);
        assert!(kappa.is_finite(), "{kappa}");
    }

    type Shortcut<L> = fn(&[L], &[L]) -> (<L as Lane>::Mask, <L as Lane>::Mask);

    /// Rows from a few values, with ties, signed zeros, infinities and NaN: wherever a
    /// shortcut of the arbitration (`scalar` in `f32`, `lanes_of` in 16 lanes) claims to know
    /// it, it is the rule's outcome through both confidences, in both alike; and it knows it
    /// often.
    fn shortcut_is_the_rule_bit_for_bit(
        scalar: Shortcut<f32>,
        lanes_of: Shortcut<crate::lane::Wide>,
    ) {
        use crate::lane::{Wide, WIDTH};
        const VALUES: [f32; 12] = [
            0.0,
            -0.0,
            0.1,
            -0.1,
            1.0e-8,
            5.0,
            -5.0,
            90.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            1.0e30,
        ];
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut pick = |n: usize| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1);
            (state >> 33) as usize % n
        };
        let (mut known_lanes, mut acting) = (0, 0);
        for n in [2usize, 4, 8, 9] {
            for _ in 0..2000 {
                // Mostly small alphabets, so that ties are common.
                let rows: Vec<[Vec<f32>; 2]> = (0..WIDTH)
                    .map(|_| {
                        let alphabet = 2 + pick(VALUES.len() - 1);
                        std::array::from_fn(|_| (0..n).map(|_| VALUES[pick(alphabet)]).collect())
                    })
                    .collect();
                let mut want_bits = 0u32;
                let mut known_bits = 0u32;
                for (l, [task, signal]) in rows.iter().enumerate() {
                    let rule =
                        instruction_model_acts(false, true, confidence(task), confidence(signal));
                    let (known, acts) = scalar(task, signal);
                    if known {
                        assert_eq!(acts, rule, "{task:?} {signal:?}");
                        known_lanes += 1;
                        acting += usize::from(rule);
                        known_bits |= 1 << l;
                        want_bits |= u32::from(rule) << l;
                    }
                }
                let lanes = |k: usize| -> Vec<Wide> {
                    (0..n)
                        .map(|a| Wide::new(std::array::from_fn(|l| rows[l][k][a])))
                        .collect()
                };
                let (known, acts) = lanes_of(&lanes(0), &lanes(1));
                assert_eq!(Wide::mask_bits(known), known_bits);
                assert_eq!(Wide::mask_bits(acts) & known_bits, want_bits);
            }
        }
        // 4 × 2000 × 16 lanes: the shortcut covers a good share, both ways.
        assert!(known_lanes > 20_000, "{known_lanes}");
        assert!(
            acting > 2_000 && acting < known_lanes - 2_000,
            "{acting} of {known_lanes}"
        );
    }

    #[test]
    fn arbitration_at_ties_is_the_rule_bit_for_bit() {
        shortcut_is_the_rule_bit_for_bit(
            instruction_model_acts_at_ties,
            instruction_model_acts_at_ties,
        );
    }

    #[test]
    fn arbitration_at_ties_by_bounds_is_the_rule_bit_for_bit() {
        shortcut_is_the_rule_bit_for_bit(
            instruction_model_acts_bounded,
            instruction_model_acts_bounded,
        );
    }

    /// Rows of preferences near each other, so that the two confidences are often close,
    /// besides ties, infinities and NaN: wherever the bounds claim to know the arbitration,
    /// it is the rule's outcome through both confidences, in `f32` and in 16 lanes alike;
    /// and they know it in many lanes.
    #[test]
    fn arbitration_by_bounds_is_the_rule_bit_for_bit() {
        use crate::lane::{Wide, WIDTH};
        const SPECIAL: [f32; 6] = [
            0.0,
            -0.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            1.0e30,
        ];
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 33) as u32
        };
        let (mut lanes_seen, mut known_lanes, mut acting) = (0, 0, 0);
        for n in [2usize, 4, 8, 9, 16] {
            for round in 0..3000 {
                let mut row = |base: f32| -> Vec<f32> {
                    (0..n)
                        .map(|_| match next() % 16 {
                            0 => SPECIAL[next() as usize % SPECIAL.len()],
                            1 | 2 => base,
                            // Steps of a few ulp to a few units around the row's base.
                            k => {
                                let scale = 0.01f32.powi((k % 4) as i32);
                                base + ((next() % 2001) as f32 - 1000.0) * 1e-3 * scale
                            }
                        })
                        .collect()
                };
                let rows: Vec<[Vec<f32>; 2]> = (0..WIDTH)
                    .map(|l| {
                        let base = ((l * 37 + round * 11) % 400) as f32 * 0.01 - 2.0;
                        let task = row(base);
                        // Every so often the two rows are one (the confidences tie) or a
                        // value apart by an ulp (they are as close as they get).
                        let signal = match round % 7 {
                            0 => task.clone(),
                            1 => {
                                let mut near = task.clone();
                                let a = l % n;
                                near[a] = f32::from_bits(near[a].to_bits() + 1);
                                near
                            }
                            _ => row(base),
                        };
                        [task, signal]
                    })
                    .collect();
                let mut want_bits = 0u32;
                let mut known_bits = 0u32;
                for (l, [task, signal]) in rows.iter().enumerate() {
                    let rule =
                        instruction_model_acts(false, true, confidence(task), confidence(signal));
                    let (known, acts) = instruction_model_acts_bounded(task, signal);
                    lanes_seen += 1;
                    if known {
                        assert_eq!(acts, rule, "{task:?} {signal:?}");
                        known_lanes += 1;
                        acting += usize::from(rule);
                        known_bits |= 1 << l;
                        want_bits |= u32::from(rule) << l;
                    }
                }
                let lanes = |k: usize| -> Vec<Wide> {
                    (0..n)
                        .map(|a| Wide::new(std::array::from_fn(|l| rows[l][k][a])))
                        .collect()
                };
                let (known, acts) = instruction_model_acts_bounded(&lanes(0), &lanes(1));
                assert_eq!(Wide::mask_bits(known), known_bits);
                assert_eq!(Wide::mask_bits(acts) & known_bits, want_bits);
            }
        }
        // Two rounds in seven are ties or an ulp apart, and most rows of 16 hold a special
        // value: about half the lanes are decidable at all.
        assert!(
            known_lanes * 5 > lanes_seen * 2,
            "{known_lanes} of {lanes_seen}"
        );
        assert!(
            acting * 5 > known_lanes && acting * 5 < known_lanes * 4,
            "{acting} of {known_lanes}"
        );
    }

    #[test]
    fn the_mixtures_confidence_by_hand() {
        // Signal 0 (w 0.75) prefers action 0, signal 1 (w 0.25) action 2.
        let (a, b) = ([1.0f32, 0.0, 0.0], [0.0f32, 0.0, 2.0]);
        let mut mix = [0.0f32; 3];
        mixture(&mut mix, &a, 0.75);
        mixture(&mut mix, &b, 0.25);
        let (za, zb) = (1.0f32.exp() + 2.0, 2.0 + 2.0f32.exp());
        let want = [
            0.75 * 1.0f32.exp() / za + 0.25 / zb,
            0.75 / za + 0.25 / zb,
            0.75 / za + 0.25 * 2.0f32.exp() / zb,
        ];
        for (got, want) in mix.iter().zip(want) {
            assert!((got - want).abs() < 1e-6, "{mix:?} vs {want}");
        }
        assert!((mix.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        // π_mix ≈ (0.459, 0.203, 0.338): κ = 0.459 − 0.338, action 0 the one candidate.
        assert!((gap(&mix) - (want[0] - want[2])).abs() < 1e-6);
        assert_eq!(candidates(&mix, greedy_value(&mix)), 1.0);
        // Equal weights on opposite preferences tie: κ = 0, two candidates.
        let mut tied = [0.0f32; 3];
        mixture(&mut tied, &[1.0, 0.0, 0.0], 0.5);
        mixture(&mut tied, &[0.0, 1.0, 0.0], 0.5);
        assert_eq!(gap(&tied), 0.0);
        assert_eq!(candidates(&tied, greedy_value(&tied)), 3.0);
    }

    #[test]
    fn arbitration_picks_the_more_confident_model() {
        assert!(instruction_model_acts(false, true, 0.1f32, 0.2));
        assert!(
            !instruction_model_acts(false, true, 0.2f32, 0.2),
            "a tie keeps the task model"
        );
        assert!(
            !instruction_model_acts(false, false, 0.0f32, 0.9),
            "no signal, no instruction model"
        );
        assert!(
            instruction_model_acts(true, true, 0.9f32, 0.0),
            "im-only ignores confidence"
        );
        assert!(!instruction_model_acts(true, false, 0.0f32, 0.9));
    }

    #[test]
    fn the_decision_confidence_is_the_acting_policys() {
        assert_eq!(decision_confidence(false, true, 0.1f32, 0.3), 0.3);
        assert_eq!(decision_confidence(false, true, 0.4f32, 0.3), 0.4);
        assert_eq!(decision_confidence(false, false, 0.1f32, 0.3), 0.1);
        assert_eq!(decision_confidence(true, true, 0.4f32, 0.3), 0.3);
        assert_eq!(decision_confidence(true, false, 0.4f32, 0.3), 0.4);
    }

    #[test]
    fn greedy_choice_without_exploration_spreads_over_ties_only() {
        let mut stream = Stream::for_session(7, 0);
        let mut seen = [0u32; 8];
        for _ in 0..4000 {
            seen[choose_action(0b0010_0100, 8, 0.0, &mut stream) as usize] += 1;
        }
        assert_eq!(seen.iter().sum::<u32>(), seen[2] + seen[5]);
        // Binomial(4000, 1/2): sd ≈ 31.6, ±6 sd.
        assert!((seen[2] as f64 - 2000.0).abs() < 190.0, "{seen:?}");
        // A single candidate and ε = 0 draws nothing.
        let before = stream.clone().draw();
        assert_eq!(choose_action(0b1000, 8, 0.0, &mut stream), 3);
        assert_eq!(stream.draw(), before);
    }

    #[test]
    fn no_candidate_means_any_action() {
        let mut stream = Stream::for_session(3, 0);
        let mut seen = [0u32; 4];
        for _ in 0..4000 {
            seen[choose_action(0, 4, 0.0, &mut stream) as usize] += 1;
        }
        // Binomial(4000, 1/4): sd ≈ 27.4; ±6 sd.
        for count in seen {
            assert!((count as f64 - 1000.0).abs() < 165.0, "{seen:?}");
        }
        for epsilon in [0.0, 0.5, 1.0] {
            assert!(choose_action(0, 4, epsilon, &mut stream) < 4);
        }
    }

    #[test]
    fn epsilon_decays_to_zero() {
        assert_eq!(epsilon_at(0.1, 0.001, 0), 0.1);
        assert!((epsilon_at(0.1, 0.001, 50) - 0.05).abs() < 1e-12);
        assert_eq!(epsilon_at(0.1, 0.001, 150), 0.0);
    }
}
