//! `tics task`: task files (SPEC §10). `tics task export DOMAIN` writes a built-in domain as a
//! task file, which `--domain task --task FILE` runs bit for bit as the built-in
//! (`tests/task_files.rs` holds it for every model).

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand};

use crate::config::{Config, DomainKind, Representation};
use crate::domain::task;

#[derive(Debug, Args)]
pub struct TaskArgs {
    #[command(subcommand)]
    command: TaskCommand,
}

#[derive(Debug, Subcommand)]
enum TaskCommand {
    /// Write a built-in domain as a task file, on stdout or to --out.
    Export(ExportArgs),
}

#[derive(Debug, Args)]
struct ExportArgs {
    /// The built-in domain.
    #[arg(value_parser = super::one_of(&DomainKind::ALL, DomainKind::name))]
    domain: DomainKind,
    /// With `maze`: the map file to export instead of the shipped map.
    #[arg(long, value_name = "FILE")]
    map: Option<PathBuf>,
    /// With `robot-sorting`: what the learner sees of the object (SPEC §8).
    #[arg(long, value_parser = super::one_of(Representation::ALL, Representation::name), default_value = "small")]
    representation: Representation,
    /// Write the task file here instead of on stdout.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
}

pub fn run(args: TaskArgs) -> anyhow::Result<()> {
    match args.command {
        TaskCommand::Export(args) => export(args),
    }
}

fn export(args: ExportArgs) -> anyhow::Result<()> {
    let config = Config {
        domain: args.domain,
        map: args.map.clone(),
        representation: args.representation,
        ..Config::default()
    };
    config.validate().context("checking the domain")?;
    if let Some(path) = &args.out {
        crate::shell::store::check_output_path(path, "--out")?;
    }
    let domain = crate::shell::maps::load_domain(&config).context("building the domain")?;
    let name = match (&args.map, args.domain) {
        (Some(path), _) => path
            .file_stem()
            .map_or_else(|| "map".to_string(), |s| s.to_string_lossy().into_owned()),
        (None, DomainKind::RobotSorting) => format!("robot-sorting-{}", args.representation),
        (None, kind) => kind.name().to_string(),
    };
    let text = task::write(&domain, &name);
    match &args.out {
        None => super::write_stdout(&text),
        // As every file a user names for output: written whole or not at all, and only
        // over a regular file.
        Some(path) => crate::shell::store::write_output(path, text.as_bytes(), "--out")
            .with_context(|| format!("writing the task file {}", path.display())),
    }
}
