//! The table of parameters ([`crate::config::parameters`]) against every place the shell
//! derives from it: the `tics run` flags, the sweep keys and values, the dataset's columns and
//! the report's reading of them. The tests walk the table and name no parameter, but for the
//! rules that are explicit code (a map goes with the maze; the seed is the sweep's).

use std::path::Path;

use clap::{Args, FromArgMatches};

use crate::config::{Config, Parameter, Relevance, Value, ValueKind, PARAMETERS};
use crate::engine::{self, EngineKind, RunOptions};
use crate::shell::cli::ConfigArgs;
use crate::shell::report::{self, Options};
use crate::shell::store::{self, ResultsDir};
use crate::shell::{dataset, maps, sweep};

/// A valid map other than the shipped ones, for a moved `map`.
const MAP: &str = "####\n#.G#\n####\n";

/// `tics run`'s configuration flags parsed from `args` (after the subcommand).
fn run_flags(args: &[String]) -> Result<ConfigArgs, clap::Error> {
    let command = ConfigArgs::augment_args(clap::Command::new("run"));
    let matches = command
        .try_get_matches_from(std::iter::once("run".to_string()).chain(args.iter().cloned()))?;
    ConfigArgs::from_arg_matches(&matches)
}

/// `value` as a TOML value.
fn toml(value: &Value) -> String {
    match value {
        Value::Text(text) => format!("\"{text}\""),
        other => other.to_string(),
    }
}

/// Whether the dataset may hold a null for `p`.
fn nullable(p: &Parameter) -> bool {
    p.optional || p.relevance != Relevance::Always
}

#[test]
fn every_flag_sets_its_parameter_and_only_it() {
    let none = run_flags(&[]).unwrap();
    assert_eq!(none.config, Config::default());
    assert!(none.given.is_empty());
    for p in PARAMETERS {
        let flag = format!("--{}", p.name);
        let parsed = run_flags(&[flag.clone(), p.moved().to_string()]).unwrap();
        assert_eq!(p.get(&parsed.config), Some(p.moved()), "{flag}");
        assert_eq!(parsed.given, [p.name]);
        let mut back = parsed.config.clone();
        p.reset(&mut back, &Config::default());
        assert_eq!(
            back,
            Config::default(),
            "{flag} set more than its parameter"
        );
        // A flag given at its default is still given.
        if let Some(default) = p.default_value() {
            let parsed = run_flags(&[flag.clone(), default.to_string()]).unwrap();
            assert_eq!(
                (parsed.config, parsed.given),
                (Config::default(), vec![p.name])
            );
        }
        // Numbers and texts with a fixed list refuse a word; the message names the flag.
        if p.kind != ValueKind::Text || !p.choices().is_empty() {
            let error = run_flags(&[flag.clone(), "nonsense".into()]).unwrap_err();
            assert!(error.to_string().contains(&flag), "{error}");
        }
    }
    let help = ConfigArgs::augment_args(clap::Command::new("run"))
        .render_help()
        .to_string();
    for p in PARAMETERS {
        let shown = p
            .default_value()
            .map_or_else(String::new, |d| format!("[default: {d}]"));
        assert!(help.contains(&format!("--{}", p.name)), "{help}");
        assert!(help.contains(&shown), "{help}");
        for choice in p.choices() {
            assert!(help.contains(choice), "{help}");
        }
    }
}

#[test]
fn every_sweep_key_takes_its_parameter() {
    for p in PARAMETERS {
        let Some(default) = p.default_value() else {
            // A map: one value, with the maze (the grid does not read the file).
            let text = format!(
                "name = \"t\"\nseed = 1\n[[experiment]]\nname = \"e\"\ndomain = \"maze\"\n{} = {}\n",
                p.name,
                toml(&p.moved())
            );
            let grid = sweep::Sweep::grid("t.toml", &text).unwrap();
            assert_eq!(p.get(&grid.points[0].config), Some(p.moved()));
            continue;
        };
        let mut line = format!("{} = [{}, {}]", p.name, toml(&default), toml(&p.moved()));
        if p.name == "learner" {
            // q-robot has models FB and FB+RU only.
            line.push_str("\nmodel = \"FB+RU\"");
        }
        let text = format!("name = \"t\"\nseed = 1\n[[experiment]]\nname = \"e\"\n{line}\n");
        let parsed = sweep::parse("t.toml", &text, Path::new(""));
        if let Err(crate::Error::Sweep { message, line, .. }) = &parsed {
            // The seed is the sweep's alone: refused in an experiment, set at the top.
            assert!(message.contains("seed is the sweep's"), "{message}");
            assert_eq!(*line, Some(5));
            let text = format!(
                "name = \"t\"\n{} = {}\n[[experiment]]\nname = \"e\"\n",
                p.name,
                p.moved()
            );
            let parsed = sweep::parse("t.toml", &text, Path::new("")).unwrap();
            assert_eq!(p.get(&parsed.points[0].config), Some(p.moved()));
            continue;
        }
        let parsed = parsed.unwrap();
        let got: Vec<Option<Value>> = parsed.points.iter().map(|q| p.get(&q.config)).collect();
        assert_eq!(got, [Some(default), Some(p.moved())], "{}", p.name);
        assert_eq!(
            parsed.points[1].swept,
            [(p.name.to_string(), p.moved().to_string())]
        );
        // A value of another type is refused on its line, naming the key.
        let text = format!(
            "name = \"t\"\nseed = 1\n[[experiment]]\nname = \"e\"\n{} = true\n",
            p.name
        );
        match sweep::parse("t.toml", &text, Path::new("")) {
            Err(crate::Error::Sweep { message, line, .. }) => {
                assert_eq!(line, Some(5), "{message}");
                assert!(message.contains(&format!("`{}`", p.name)), "{message}");
            }
            other => panic!("{}: {other:?}", p.name),
        }
    }
}

#[test]
fn every_parameter_has_its_column_in_both_datasets() {
    for schema in [dataset::sessions_schema(), dataset::curves_schema()] {
        for p in PARAMETERS {
            let field = schema.field_with_name(p.field).unwrap();
            assert_eq!(
                field.data_type(),
                &dataset::data_type(p.kind),
                "{}",
                p.field
            );
            assert_eq!(field.is_nullable(), nullable(p), "{}", p.field);
        }
        // The configuration columns follow `config_index`, in the dataset's order.
        let names: Vec<&str> = schema.fields().iter().map(|f| f.name().as_str()).collect();
        let config: Vec<&str> = dataset::config_parameters()
            .iter()
            .map(|p| p.field)
            .collect();
        assert_eq!(names[0], "config_index");
        assert_eq!(names[1..=config.len()], config[..]);
    }
}

/// The report's candidates for the swept parameter are the ones `analysis/tables.py` tries,
/// in its order: the CSV both print must agree.
#[test]
fn the_report_tries_the_parameters_the_python_analysis_tries() {
    let tables =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("analysis/tables.py"))
            .unwrap();
    let list = tables
        .split("PARAMETERS = [")
        .nth(1)
        .and_then(|rest| rest.split(']').next())
        .unwrap();
    let python: Vec<&str> = list
        .split(',')
        .map(|s| s.trim().trim_matches('"'))
        .filter(|s| !s.is_empty())
        .collect();
    let rust: Vec<&str> = (0..python.len() + 1).map(report::swept_name).collect();
    assert_eq!(rust[..python.len()], python[..]);
    assert_eq!(rust[python.len()], "", "the report tries more than Python");
}

/// Each parameter moved off its default in an experiment of its own, run small, written as
/// `tics sweep` writes it and read back by the report: the report finds every value the
/// dataset recorded, null where the model ignores it, and takes a swept parameter that varies
/// for the experiment's.
#[test]
fn the_report_reads_back_every_parameter() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("moved.map"), MAP).unwrap();
    let mut text = "name = \"t\"\nseed = 0\n[defaults]\nsessions = 2\nepisodes = 200\nmax-steps = 20\nstable-episodes = 1\n".to_string();
    let mut tested = Vec::new();
    for p in PARAMETERS {
        let values = match p.default_value() {
            // q-robot has models FB and FB+RU only.
            Some(default) if p.name == "learner" => format!(
                "[{}, {}]\nmodel = \"FB+RU\"",
                toml(&default),
                toml(&p.moved())
            ),
            Some(default) => format!("[{}, {}]", toml(&default), toml(&p.moved())),
            None => format!("[{}]\ndomain = \"maze\"", toml(&p.moved())),
        };
        // The seed is the sweep's, set at the top: the test above covers it.
        if p.name == "seed" {
            continue;
        }
        text.push_str(&format!(
            "[[experiment]]\nname = \"{}\"\n{} = {values}\n",
            p.field, p.name
        ));
        tested.push(p);
    }
    let sweep = sweep::parse("t.toml", &text, dir.path()).unwrap();
    let results = ResultsDir::new(dir.path().join("out"));
    for point in &sweep.points {
        let domain = maps::load_domain(&point.config).unwrap();
        let experiment =
            engine::run(&point.config, &domain, &RunOptions::new(EngineKind::Batch)).unwrap();
        let identity = store::Identity::of(&sweep, point, &domain);
        let metadata = store::provenance(&sweep, point, &identity, &domain, 0.0);
        let batch = dataset::sessions_batch(point, &domain, &experiment).unwrap();
        store::write_parquet(&results.sessions_path(point), &[batch], metadata).unwrap();
    }
    let (records, _) = report::read_sessions(&dir.path().join("out"), Options::default()).unwrap();
    assert_eq!(records.len(), sweep.points.len());
    for record in &records {
        let point = &sweep.points[record.config_index as usize];
        let recorded = point.recorded_config();
        for p in PARAMETERS {
            let expected = recorded
                .uses(p.relevance)
                .then(|| p.get(&recorded))
                .flatten();
            assert_eq!(
                record.value(p.name),
                expected.as_ref(),
                "{}: {}",
                point.experiment,
                p.name
            );
        }
    }
    let csv = report::csv(&records, 99.0, None);
    for p in tested {
        let varies = p.swept && p.default_value().is_some() && Config::default().uses(p.relevance);
        let wanted = if varies { p.field } else { "" };
        for line in csv
            .lines()
            .filter(|l| l.starts_with(&format!("{},", p.field)))
        {
            assert_eq!(line.split(',').nth(5), Some(wanted), "{line}");
        }
    }
}
