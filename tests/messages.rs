//! Messages that name the fix: bad input refused with exit status 2 and a message that says
//! what is wrong and how to write it, before anything runs or is written; and a header that
//! shows the configuration that ran, not a setting that was ignored.

mod common;

use std::path::Path;
use std::process::Output;

use common::tics;

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Asserts that `out` was refused as input (exit 2) without printing anything on stdout;
/// returns its stderr.
fn refused(out: &Output) -> String {
    let text = stderr(out);
    assert_eq!(out.status.code(), Some(2), "{text}");
    assert!(
        out.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    text
}

/// A short run's flags, so that a command that is accepted ends in a moment.
const SHORT: [&str; 6] = [
    "--sessions",
    "4",
    "--episodes",
    "20",
    "--stable-episodes",
    "2",
];

fn run(dir: &Path, flags: &[&str]) -> Output {
    let mut args = vec!["run"];
    args.extend(SHORT);
    args.extend(flags);
    tics(dir, &args)
}

#[test]
fn a_negative_number_after_its_flag_is_told_to_join_it_with_equals() {
    let dir = tempfile::tempdir().unwrap();
    for (flags, fix) in [
        (&["--beta", "-0"][..], "'--beta=-0'"),
        // clap reads `-0.1` as the short flags `-0`, `-.`, `-1`: the tip names the whole word.
        (&["--epsilon-decay", "-0.1"][..], "'--epsilon-decay=-0.1'"),
        (&["--threads", "-1"][..], "'--threads=-1'"),
    ] {
        let text = refused(&run(dir.path(), flags));
        assert!(text.contains(fix), "{flags:?}: {text}");
        assert!(text.contains("read as a flag"), "{text}");
        // clap's own tip, `-- -0`, would make the value an argument of its own.
        assert!(!text.contains("use '--"), "{text}");
    }
    // Written so, the value is the flag's: -0 is a step size, and the run goes ahead.
    let out = run(dir.path(), &["--beta=-0"]);
    assert!(out.status.success(), "{}", stderr(&out));
    // A flag that takes no value gets no such tip: `--json=-0` would be wrong too.
    let text = refused(&run(dir.path(), &["--json", "-0"]));
    assert!(text.contains("unexpected argument '-0'"), "{text}");
    assert!(!text.contains("--json=-0"), "{text}");
}

#[test]
fn a_file_that_is_not_text_is_named_as_such() {
    let dir = tempfile::tempdir().unwrap();
    // A binary file: valid ASCII up to byte 4, then a byte that starts no UTF-8 character.
    let bytes = b"####\xff\xfe\x00\x01\n";
    for name in ["binary.map", "binary.toml"] {
        std::fs::write(dir.path().join(name), bytes).unwrap();
    }
    let text = refused(&run(
        dir.path(),
        &["--domain", "maze", "--map", "binary.map"],
    ));
    assert!(
        text.contains(
            "binary.map is not text: a map file must be UTF-8 text, and byte 4 of it is not"
        ),
        "{text}"
    );
    assert!(
        text.contains("check that the path names the map file"),
        "{text}"
    );
    let out = tics(dir.path(), &["sweep", "binary.toml", "--out", "out"]);
    let text = refused(&out);
    assert!(
        text.contains("binary.toml is not text: a sweep file must be UTF-8 text"),
        "{text}"
    );
    assert!(!dir.path().join("out").exists(), "a refused sweep wrote");
    // A map written in another encoding (Latin-1's `é` in a comment-free grid) is no better.
    std::fs::write(dir.path().join("latin1.map"), b"####\n#.G#\n#\xe9##\n").unwrap();
    let text = refused(&run(
        dir.path(),
        &["--domain", "maze", "--map", "latin1.map"],
    ));
    assert!(text.contains("latin1.map is not text"), "{text}");
    assert!(text.contains("byte 11"), "{text}");
}

#[test]
fn the_header_shows_the_configuration_that_ran() {
    let dir = tempfile::tempdir().unwrap();
    // FB has no decision rule (SPEC §6): warned about, and not shown as if it had run.
    let out = run(dir.path(), &["--model", "FB", "--decision", "im-only"]);
    let text = stderr(&out);
    assert!(out.status.success(), "{text}");
    assert!(
        text.contains("warning: --decision has no effect on model FB"),
        "{text}"
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let header = stdout.lines().next().unwrap();
    assert_eq!(header, "sorting FB, 4 sessions × 20 episodes, seed 0");
    // Where the model has one, the decision rule is shown.
    let out = run(dir.path(), &["--model", "FB+PU", "--decision", "im-only"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        stdout.lines().next().unwrap(),
        "sorting FB+PU im-only, 4 sessions × 20 episodes, seed 0"
    );
}

#[test]
fn bench_refuses_counts_it_cannot_run_before_it_prints() {
    let dir = tempfile::tempdir().unwrap();
    for (flag, value) in [
        ("--runs", "0"),
        ("--runs", "4294967295"),
        ("--sessions", "0"),
        ("--episodes", "0"),
    ] {
        let text = refused(&tics(dir.path(), &["bench", flag, value]));
        assert!(
            text.contains(&format!("invalid value '{value}' for '{flag}")),
            "{flag} {value}: {text}"
        );
        assert!(text.contains("is not in 1.."), "{text}");
    }
    // Counts the machine cannot hold are refused by the memory estimate, before any work.
    let text = refused(&tics(dir.path(), &["bench", "--sessions", "4294967295"]));
    assert!(text.contains("memory"), "{text}");
}
