//! Balanced plans: `tics sweep --plan` is deterministic, covers every session of
//! every configuration once, balances better than `config_index % N`, and its shards run
//! the sweep exactly once.

mod common;

use std::path::Path;

use common::{dataset_files, rows, succeeded, tics};
use tics::shell::table::Table;

fn plan_json(dir: &Path, sweep: &str, workers: &str, file: &str) -> serde_json::Value {
    succeeded(&tics(
        dir,
        &[
            "sweep",
            sweep,
            "--plan",
            "--workers",
            workers,
            "--plan-out",
            file,
        ],
    ));
    serde_json::from_str(&std::fs::read_to_string(dir.join(file)).unwrap()).unwrap()
}

fn repo(path: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(path)
        .display()
        .to_string()
}

/// Every session of every configuration is in exactly one unit.
fn assert_covers_once(plan: &serde_json::Value, sweep: &tics::shell::sweep::Sweep) {
    let mut covered: Vec<Vec<(u64, u64)>> = vec![Vec::new(); sweep.points.len()];
    for unit in plan["units"].as_array().unwrap() {
        let range = unit["sessions"].as_array().unwrap();
        covered[unit["config_index"].as_u64().unwrap() as usize]
            .push((range[0].as_u64().unwrap(), range[1].as_u64().unwrap()));
    }
    for (point, mut ranges) in sweep.points.iter().zip(covered) {
        ranges.sort_unstable();
        let mut next = 0;
        for (a, b) in ranges {
            assert_eq!(a, next, "{}", point.id());
            assert!(b > a);
            next = b;
        }
        assert_eq!(next, u64::from(point.config.sessions), "{}", point.id());
    }
}

#[test]
fn the_paper_plan_is_deterministic_covers_every_session_and_beats_modulo() {
    let work = tempfile::tempdir().unwrap();
    let dir = work.path();
    let paper = repo("sweeps/paper.toml");
    let first = plan_json(dir, &paper, "8", "a.json");
    let second = plan_json(dir, &paper, "8", "b.json");
    assert_eq!(first, second);
    assert_eq!(
        std::fs::read(dir.join("a.json")).unwrap(),
        std::fs::read(dir.join("b.json")).unwrap()
    );
    let sweep = tics::shell::sweep::Sweep::load(Path::new(&paper)).unwrap();
    assert_covers_once(&first, &sweep);
    let makespan = first["makespan_cost"].as_u64().unwrap();
    let modulo = first["modulo_makespan_cost"].as_u64().unwrap();
    assert!(makespan <= modulo, "{makespan} > {modulo}");
    assert!(
        first["cost_imbalance"].as_f64().unwrap()
            <= first["modulo_cost_imbalance"].as_f64().unwrap()
    );
    // Units are listed costliest first, each on a worker; none costs more than a quarter of
    // the mean load (the paper sweep has no configuration of one session, which could). The
    // costs weigh the steps: units of equal steps but other models cost differently.
    let units = first["units"].as_array().unwrap();
    let cost = |u: &serde_json::Value| u["estimated_cost"].as_u64().unwrap();
    let mean = units.iter().map(cost).sum::<u64>() as f64 / 8.0;
    assert!(units.iter().all(|u| cost(u) as f64 <= mean / 4.0));
    let costs: Vec<u64> = units.iter().map(cost).collect();
    assert!(costs.windows(2).all(|w| w[0] >= w[1]));
    assert!(units
        .iter()
        .all(|u| (1..=8).contains(&u["worker"].as_u64().unwrap())));
    let per_step: Vec<f64> = units
        .iter()
        .map(|u| cost(u) as f64 / u["estimated_steps"].as_u64().unwrap() as f64)
        .collect();
    let (low, high) = per_step
        .iter()
        .fold((f64::MAX, 0.0f64), |(l, h), &c| (l.min(c), h.max(c)));
    assert!(high > 1.3 * low, "costs per step from {low} to {high} ns");
    // The table names the makespans, in CPU seconds of the weighted cost.
    let printed = tics(dir, &["sweep", &paper, "--plan", "--workers", "8"]);
    let text = String::from_utf8_lossy(&printed.stdout);
    assert!(
        text.contains(&format!(
            "predicted makespan: {:.1} CPU s of one thread",
            makespan as f64 / 1e9
        )),
        "{text}"
    );
    assert!(
        text.contains(&format!(
            "in session-steps {}",
            first["makespan_steps"].as_u64().unwrap()
        )),
        "{text}"
    );
}

#[test]
fn the_shards_of_a_plan_run_the_quick_sweep_exactly_once() {
    let work = tempfile::tempdir().unwrap();
    let dir = work.path();
    std::fs::copy(repo("sweeps/quick.toml"), dir.join("quick.toml")).unwrap();
    succeeded(&tics(
        dir,
        &["sweep", "quick.toml", "--out", "single", "--no-report"],
    ));
    let plan = plan_json(dir, "quick.toml", "8", "plan.json");
    let sweep = tics::shell::sweep::Sweep::load(&dir.join("quick.toml")).unwrap();
    assert_covers_once(&plan, &sweep);
    for k in 1..=8 {
        let shard = format!("{k}/8");
        succeeded(&tics(
            dir,
            &[
                "sweep",
                "quick.toml",
                "--out",
                "sharded",
                "--shard",
                &shard,
                "--plan",
                "plan.json",
                "--no-report",
            ],
        ));
    }
    let single = String::from_utf8(tics(dir, &["report", "single"]).stdout).unwrap();
    let sharded = String::from_utf8(tics(dir, &["report", "sharded"]).stdout).unwrap();
    assert_eq!(single, sharded);
    // Whole units are the single run's files; a split one's parts, in session order, hold
    // its rows.
    let (single_dir, sharded_dir) = (dir.join("single"), dir.join("sharded"));
    let sharded_files = dataset_files(&sharded_dir);
    for f in dataset_files(&single_dir) {
        let name = f
            .file_name()
            .unwrap()
            .to_string_lossy()
            .replace(".parquet", "");
        if sharded_files.contains(&f) {
            assert_eq!(rows(&single_dir.join(&f)), rows(&sharded_dir.join(&f)));
            continue;
        }
        let parts: Vec<_> = sharded_files
            .iter()
            .filter(|p| p.parent() == f.parent())
            .filter(|p| {
                p.file_name()
                    .unwrap()
                    .to_string_lossy()
                    .starts_with(&format!("{name}.part-"))
            })
            .collect();
        assert!(parts.len() > 1, "{}", f.display());
        if f.starts_with("sessions") {
            let joined: Vec<_> = parts
                .iter()
                .flat_map(|p| rows(&sharded_dir.join(p)))
                .collect();
            let joined = Table::concat(joined[0].schema().clone(), &joined).unwrap();
            let expected = rows(&single_dir.join(&f));
            let expected = Table::concat(expected[0].schema().clone(), &expected).unwrap();
            assert_eq!(joined, expected, "{}", f.display());
        }
    }
    // A plan made on the finished directory has nothing left to assign.
    succeeded(&tics(
        dir,
        &[
            "sweep",
            "quick.toml",
            "--plan",
            "--workers",
            "8",
            "--out",
            "sharded",
            "--plan-out",
            "after.json",
        ],
    ));
    let after: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("after.json")).unwrap()).unwrap();
    assert!(after["units"]
        .as_array()
        .unwrap()
        .iter()
        .all(|u| u["done"] == true && u["worker"].is_null()));

    // A plan written before the costs were weighed (no cost fields) still runs its shard:
    // on the finished directory, it finds its units done.
    let mut old = plan.clone();
    for key in [
        "cost_unit",
        "makespan_cost",
        "cost_imbalance",
        "modulo_makespan_cost",
        "modulo_cost_imbalance",
    ] {
        old.as_object_mut().unwrap().remove(key).unwrap();
    }
    for unit in old["units"].as_array_mut().unwrap() {
        unit.as_object_mut()
            .unwrap()
            .remove("estimated_cost")
            .unwrap();
    }
    std::fs::write(dir.join("old.json"), old.to_string()).unwrap();
    let out = tics(
        dir,
        &[
            "sweep",
            "quick.toml",
            "--out",
            "sharded",
            "--shard",
            "2/8",
            "--plan",
            "old.json",
            "--no-report",
        ],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("0 to run"), "{stderr}");

    // A plan for another number of workers, or of an edited sweep, is refused.
    let out = tics(
        dir,
        &[
            "sweep",
            "quick.toml",
            "--out",
            "x",
            "--shard",
            "1/4",
            "--plan",
            "plan.json",
        ],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("was made for 8 workers"));
    let edited = std::fs::read_to_string(dir.join("quick.toml"))
        .unwrap()
        .replace("sessions = 100", "sessions = 101");
    std::fs::write(dir.join("quick.toml"), edited).unwrap();
    let out = tics(
        dir,
        &[
            "sweep",
            "quick.toml",
            "--out",
            "x",
            "--shard",
            "1/8",
            "--plan",
            "plan.json",
        ],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("not of quick.toml as written now"),
        "{stderr}"
    );
    assert!(
        stderr.contains("make a new plan with --plan-out"),
        "{stderr}"
    );
    assert!(!dir.join("x").exists());
}
