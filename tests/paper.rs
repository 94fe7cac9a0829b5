//! The paper's qualitative findings (SPEC §7), with a fixed seed and a few hundred sessions.
//!
//! Each comparison is of the median steps to convergence: over 200 sessions the median's
//! standard error is a few percent of its value, while the paper's gaps are factors of 3
//! to 25, so the orderings below cannot flip by chance.

use tics::config::{Config, Decision, DomainKind};
use tics::engine::{self, EngineKind, RunOptions};
use tics::measure::CriterionSummary;

fn summary(domain: DomainKind, model: &str, decision: Decision) -> Vec<CriterionSummary> {
    let config = Config {
        domain,
        model: model.parse().unwrap(),
        decision,
        sessions: 200,
        seed: 2024,
        ..Config::default()
    };
    let d = config.build_domain(None).unwrap();
    engine::run(&config, &d, &RunOptions::new(EngineKind::Batch))
        .unwrap()
        .summary(&d)
}

fn median(summary: &[CriterionSummary], criterion: &str) -> f64 {
    let c = summary.iter().find(|c| c.criterion == criterion).unwrap();
    assert_eq!(c.not_converged, 0, "{criterion}: {c:?}");
    c.p50.unwrap()
}

#[test]
fn instructions_speed_up_feedback_learning_on_both_domains() {
    for (domain, criterion) in [
        (DomainKind::Sorting, "sort4"),
        (DomainKind::Maze, "horizon"),
    ] {
        let with = median(&summary(domain, "FB+PU", Decision::Arbitrate), criterion);
        let without = median(&summary(domain, "FB", Decision::Arbitrate), criterion);
        assert!(
            with * 2.5 < without,
            "{domain}: FB+PU {with} vs FB {without}"
        );
    }
}

#[test]
fn instructions_speed_up_reward_learning() {
    let with = median(
        &summary(DomainKind::Sorting, "RL+PU", Decision::Arbitrate),
        "sort5",
    );
    let without = median(
        &summary(DomainKind::Sorting, "RL", Decision::Arbitrate),
        "sort5",
    );
    assert!(with * 1.3 < without, "RL+PU {with} vs RL {without}");
}

#[test]
fn reward_alone_settles_on_five_step_sorting() {
    let rl = summary(DomainKind::Sorting, "RL", Decision::Arbitrate);
    let (sort4, sort5) = (&rl[0], &rl[1]);
    // The paper: 716 of 1000 sessions never converge under sort4. Of 200 sessions that is
    // 143, with a binomial standard deviation of √(200 · 0.716 · 0.284) ≈ 6.4: the bounds
    // are three of them either side.
    eprintln!("sort4 {sort4:?}\nsort5 {sort5:?}");
    assert!((124..=162).contains(&sort4.not_converged), "{sort4:?}");
    assert!(
        sort5.not_converged * 4 <= sort4.not_converged,
        "{sort5:?} vs {sort4:?}"
    );
}

#[test]
fn interpretation_alone_learns_from_feedback_as_fast_as_with_arbitration() {
    let im_only = median(
        &summary(DomainKind::Sorting, "FB+PU", Decision::ImOnly),
        "sort4",
    );
    let full = median(
        &summary(DomainKind::Sorting, "FB+PU", Decision::Arbitrate),
        "sort4",
    );
    let fb = median(
        &summary(DomainKind::Sorting, "FB", Decision::Arbitrate),
        "sort4",
    );
    eprintln!("im-only {im_only}, arbitrate {full}, FB {fb}");
    // As fast: the medians within 20 % of each other, several of their standard errors
    // (a few percent each over 200 sessions).
    assert!(
        im_only <= full * 1.2 && full <= im_only * 1.2,
        "im-only {im_only}, arbitrate {full}"
    );
    // And both far faster than feedback alone.
    assert!(
        im_only * 2.5 < fb && full * 2.5 < fb,
        "im-only {im_only}, arbitrate {full}, FB {fb}"
    );
}
