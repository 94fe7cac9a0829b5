//! One configuration as read back from its sessions file (SPEC §5's measures, the columns of
//! [`crate::shell::dataset`]): every parameter's recorded value, a
//! [`CriterionSample`] per criterion (the type that computes `tics run`'s figures too) and
//! the sessions' behaviour. Every column is checked for its name and type, and a row whose
//! `converged` disagrees with its nulls is refused, naming the file.

use std::fs::File;
use std::path::Path;

use super::swept_parameters;
use crate::config::{Parameter, Relevance, Value, ValueKind, PARAMETERS};
use crate::measure::{BehaviourSample, Converged, CriterionSample, SampleBuilder, MEASURES};
use crate::shell::table::{Column, Reader, Strings, Table};
use crate::Error;

/// One configuration as read back from its sessions file.
#[derive(Clone, Debug, PartialEq)]
pub struct ConfigRecord {
    /// From the Hive path, `experiment=NAME`.
    pub experiment: String,
    pub config_index: u32,
    /// Every parameter's recorded value, one per entry of [`PARAMETERS`]; `None` where the
    /// column is null: a parameter the model ignores, or no map.
    pub parameters: Vec<Option<Value>>,
    /// In the domain's criterion order.
    pub criteria: Vec<CriterionSample>,
    /// The sessions' [`MEASURES`], from the rows of the first criterion (a file of results
    /// version 4 or earlier has none).
    pub behaviour: BehaviourSample,
}

impl ConfigRecord {
    /// The recorded value of the parameter named `name` (its `tics run` name).
    pub fn value(&self, name: &str) -> Option<&Value> {
        let i = PARAMETERS.iter().position(|p| p.name == name)?;
        self.parameters.get(i)?.as_ref()
    }

    fn text(&self, name: &str) -> Option<&str> {
        match self.value(name) {
            Some(Value::Text(text)) => Some(text),
            _ => None,
        }
    }

    /// A count that [`read_file`] found present.
    fn count(&self, name: &str) -> u32 {
        match self.value(name) {
            Some(&Value::Int(n)) => n,
            _ => 0,
        }
    }

    pub fn domain(&self) -> &str {
        self.text("domain").unwrap_or_default()
    }

    pub fn model(&self) -> &str {
        self.text("model").unwrap_or_default()
    }

    /// `None` for a model without interpretation, which ignores it.
    pub fn decision(&self) -> Option<&str> {
        self.text("decision")
    }

    pub fn sessions(&self) -> u32 {
        self.count("sessions")
    }

    pub fn episodes(&self) -> u32 {
        self.count("episodes")
    }

    /// The value of candidate `i` ([`swept_name`]), `None` when the model ignores it.
    ///
    /// [`swept_name`]: super::swept_name
    pub fn parameter(&self, i: usize) -> Option<Value> {
        let p = swept_parameters().get(i).copied()?;
        self.value(p.name).cloned()
    }

    pub(super) fn decision_label(&self) -> String {
        self.decision().unwrap_or("-").to_string()
    }

    pub(crate) fn domain_label(&self) -> String {
        self.text("map").unwrap_or(self.domain()).to_string()
    }
}

/// Column `name` of `batch`, of the type `view` takes (`Column::u64s`, …): the column and
/// its values.
fn column<'a, T: ?Sized>(
    batch: &'a Table,
    name: &str,
    path: &Path,
    view: impl Fn(&'a Column) -> Option<&'a T>,
) -> Result<(&'a Column, &'a T), Error> {
    batch
        .column_by_name(name)
        .and_then(|c| Some((c, view(c)?)))
        .ok_or_else(|| {
            Error::dataset(
                path,
                format!("column `{name}` is missing or of the wrong type; was this file written by `tics sweep`?"),
            )
        })
}

fn optional((column, values): (&Column, &[u64]), i: usize) -> Option<u64> {
    column.is_valid(i).then(|| values[i])
}

/// Parameter `p`'s value in the first row of `batch`, from its column; `None` where the column
/// is null, which only a parameter that may be unset or ignored can be.
fn first_value(batch: &Table, p: &Parameter, path: &Path) -> Result<Option<Value>, Error> {
    fn cell<'a, A: ?Sized + 'a, T>(
        batch: &'a Table,
        p: &Parameter,
        path: &Path,
        view: impl Fn(&'a Column) -> Option<&'a A>,
        value: impl Fn(&A) -> T,
    ) -> Result<Option<T>, Error> {
        let (column, values) = column(batch, p.field, path, view)?;
        Ok(column.is_valid(0).then(|| value(values)))
    }
    let value = match p.kind {
        ValueKind::Text => cell(batch, p, path, Column::strs, |a: &Strings| {
            Value::Text(a.value(0).to_string())
        })?,
        ValueKind::Float => cell(batch, p, path, Column::f64s, |a| Value::Float(a[0]))?,
        ValueKind::Int => cell(batch, p, path, Column::u32s, |a| Value::Int(a[0]))?,
        ValueKind::Seed => cell(batch, p, path, Column::u64s, |a| Value::Seed(a[0]))?,
    };
    if value.is_none() && !p.optional && p.relevance == Relevance::Always {
        return Err(Error::dataset(
            path,
            format!(
                "column `{}` is null, but every configuration has a value; was this file written by `tics sweep`?",
                p.field
            ),
        ));
    }
    Ok(value)
}

/// Reads one sessions file into its configuration's figures.
pub(super) fn read_file(experiment: &str, path: &Path) -> Result<ConfigRecord, Error> {
    let bad = |e: &dyn std::fmt::Display| Error::dataset(path, format!("cannot read: {e}"));
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let reader = Reader::open(file).map_err(|e| bad(&e))?;
    let mut record: Option<ConfigRecord> = None;
    // In the domain's criterion order, as the rows first name them.
    let mut samples: Vec<SampleBuilder> = Vec::new();
    for group in 0..reader.num_row_groups() {
        let batch = reader.read_row_group(group).map_err(|e| bad(&e))?;
        if batch.num_rows() == 0 {
            continue;
        }
        let (_, criterion) = column(&batch, "criterion", path, Column::strs)?;
        let (_, converged) = column(&batch, "converged", path, Column::bools)?;
        let steps = column(&batch, "steps_to_convergence", path, Column::u64s)?;
        let feedback = column(&batch, "feedback_to_convergence", path, Column::u64s)?;
        let (_, instructions) = column(&batch, "instructions_total", path, Column::u64s)?;
        if record.is_none() {
            let parameters = PARAMETERS
                .iter()
                .map(|p| first_value(&batch, p, path))
                .collect::<Result<_, _>>()?;
            record = Some(ConfigRecord {
                experiment: experiment.to_string(),
                config_index: column(&batch, "config_index", path, Column::u32s)?.1[0],
                parameters,
                criteria: Vec::new(),
                behaviour: BehaviourSample::default(),
            });
        }
        let behaviour = behaviour_columns(&batch, path)?;
        for i in 0..batch.num_rows() {
            let name = criterion.value(i);
            let c = match samples.iter().position(|c| c.criterion() == name) {
                Some(c) => c,
                None => {
                    samples.push(SampleBuilder::new(name));
                    samples.len() - 1
                }
            };
            let reached = match (converged[i], optional(steps, i), optional(feedback, i)) {
                (true, Some(steps), Some(feedback)) => Some(Converged { steps, feedback }),
                (false, None, None) => None,
                _ => {
                    return Err(Error::dataset(
                        path,
                        format!("row {i}: `converged` disagrees with `steps_to_convergence`/`feedback_to_convergence` being null"),
                    ))
                }
            };
            samples[c].push(reached, instructions[i]);
            if c == 0 {
                if let (Some(columns), Some(record)) = (&behaviour, record.as_mut()) {
                    record
                        .behaviour
                        .push(std::array::from_fn(|m| columns[m](i)));
                }
            }
        }
    }
    let mut record = record.ok_or_else(|| Error::dataset(path, "has no rows"))?;
    record.criteria = samples.into_iter().map(SampleBuilder::finish).collect();
    record.behaviour = std::mem::take(&mut record.behaviour).finish();
    Ok(record)
}

/// A row's value of each of [`MEASURES`].
type MeasureColumn<'a> = Box<dyn Fn(usize) -> Option<u64> + 'a>;

/// Readers of the [`MEASURES`] columns of `batch`, or `None` for a file written before they
/// existed (results version 4 or earlier, merged only with `--allow-mixed`).
fn behaviour_columns<'a>(
    batch: &'a Table,
    path: &Path,
) -> Result<Option<[MeasureColumn<'a>; MEASURES.len()]>, Error> {
    if batch.column_by_name("values_learned").is_none() {
        return Ok(None);
    }
    let mut columns = Vec::with_capacity(MEASURES.len());
    for m in MEASURES {
        let array = batch
            .column_by_name(m.column)
            .ok_or_else(|| Error::dataset(path, format!("has no `{}` column", m.column)))?;
        let read: MeasureColumn<'a> = if let Some(a) = array.u64s() {
            Box::new(move |i| array.is_valid(i).then(|| a[i]))
        } else if let Some(a) = array.u32s() {
            Box::new(move |i| array.is_valid(i).then(|| u64::from(a[i])))
        } else {
            return Err(Error::dataset(
                path,
                format!(
                    "column `{}` is {}, not an unsigned integer",
                    m.column,
                    array.data_type()
                ),
            ));
        };
        columns.push(read);
    }
    Ok(columns.try_into().ok())
}
