//! The Contingency Model (SPEC §4.2): which signal was seen in which state.
//!
//! Counts `c(s,i)`; the signal shown for `s`, `i*(s)`, is the one with the largest count,
//! ties going to the signal that reached that count first. That rule needs no history:
//! `i*` changes only when a perceived signal's count passes the shown signal's count.

/// `i*(s)` of a state in which no signal has been perceived yet.
pub const NO_SIGNAL: u8 = u8::MAX;

/// Records signal `signal` perceived in a state whose counts row is `counts` and whose shown
/// signal is `shown`, and updates `shown`.
#[inline(always)]
pub fn perceive(counts: &mut [u32], shown: &mut u8, signal: u8) {
    let count = counts[signal as usize] + 1;
    counts[signal as usize] = count;
    if *shown == NO_SIGNAL || count > counts[*shown as usize] {
        *shown = signal;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_to_reach_a_count_keeps_it() {
        let mut counts = [0u32; 4];
        let mut shown = NO_SIGNAL;
        perceive(&mut counts, &mut shown, 2);
        assert_eq!(shown, 2);
        perceive(&mut counts, &mut shown, 1);
        assert_eq!(shown, 2, "1 only ties 2, which got there first");
        perceive(&mut counts, &mut shown, 1);
        assert_eq!(shown, 1);
        perceive(&mut counts, &mut shown, 2);
        assert_eq!(shown, 1, "2 ties again, 1 reached 2 first");
        perceive(&mut counts, &mut shown, 2);
        assert_eq!((shown, counts), (2, [0, 2, 3, 0]));
    }
}
