//! The dataset's tables in memory (SPEC §5's measures; the columns are
//! [`super::dataset`]'s): a [`Schema`] of named, typed, nullable columns and a [`Table`] of
//! [`Column`]s, each a type's values in one vector ([`Values`], text in one buffer,
//! [`Strings`]) and which rows are null. The child module `parquet` writes and reads them as
//! Parquet files; its [`Writer`], [`Reader`], [`write`] and [`to_bytes`] are re-exported
//! here, so that a caller names one module for a table and its file.
//!
//! To write: [`Table::new`] from a schema and columns, then [`write`] (or a [`Writer`] for
//! a file written table by table). To read: [`Reader::open`] and [`Reader::read_all`].

use std::fmt;
use std::sync::Arc;

// `::parquet` is the crate: the bare name here is this module's child `parquet`.
use ::parquet::errors::{ParquetError, Result};
pub use ::parquet::file::metadata::KeyValue;

mod parquet;
pub use self::parquet::{parquet_schema, to_bytes, write, Reader, Writer};

/// A column's type: the five the datasets use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DataType {
    UInt32,
    UInt64,
    Float64,
    Boolean,
    Utf8,
}

impl fmt::Display for DataType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            DataType::UInt32 => "u32",
            DataType::UInt64 => "u64",
            DataType::Float64 => "f64",
            DataType::Boolean => "bool",
            DataType::Utf8 => "text",
        })
    }
}

/// A named column of a schema; `nullable` columns may hold nulls.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Field {
    pub name: String,
    pub data_type: DataType,
    pub nullable: bool,
}

impl Field {
    pub fn new(name: impl Into<String>, data_type: DataType, nullable: bool) -> Field {
        Field {
            name: name.into(),
            data_type,
            nullable,
        }
    }

    pub fn name(&self) -> &String {
        &self.name
    }

    pub fn data_type(&self) -> &DataType {
        &self.data_type
    }

    pub fn is_nullable(&self) -> bool {
        self.nullable
    }
}

/// A table's columns, in order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Schema {
    pub fields: Vec<Field>,
}

/// Schemas are shared by the tables of a file.
pub type SchemaRef = Arc<Schema>;

impl Schema {
    pub fn new(fields: Vec<Field>) -> Schema {
        Schema { fields }
    }

    pub fn fields(&self) -> &[Field] {
        &self.fields
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.fields.iter().position(|f| f.name == name)
    }

    pub fn field_with_name(&self, name: &str) -> Option<&Field> {
        self.fields.iter().find(|f| f.name == name)
    }
}

/// A text column's values, in one buffer.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Strings {
    text: String,
    /// Where each value ends in `text`.
    ends: Vec<usize>,
}

impl Strings {
    pub fn push(&mut self, value: &str) {
        self.text.push_str(value);
        self.ends.push(self.text.len());
    }

    pub fn len(&self) -> usize {
        self.ends.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ends.is_empty()
    }

    fn range(&self, i: usize) -> std::ops::Range<usize> {
        let start = if i == 0 { 0 } else { self.ends[i - 1] };
        start..self.ends[i]
    }

    /// Value `i` (panics when out of range, as a slice does).
    pub fn value(&self, i: usize) -> &str {
        &self.text[self.range(i)]
    }

    pub fn iter(&self) -> impl Iterator<Item = &str> + '_ {
        (0..self.len()).map(|i| self.value(i))
    }
}

impl<'a> FromIterator<&'a str> for Strings {
    fn from_iter<I: IntoIterator<Item = &'a str>>(iter: I) -> Strings {
        let mut strings = Strings::default();
        for s in iter {
            strings.push(s);
        }
        strings
    }
}

/// A column's values, one per row; a null row holds the type's default (0, `false`, "").
#[derive(Clone, Debug)]
pub enum Values {
    UInt32(Vec<u32>),
    UInt64(Vec<u64>),
    Float64(Vec<f64>),
    Boolean(Vec<bool>),
    Utf8(Strings),
}

impl PartialEq for Values {
    /// Floats compare by their bits: a table equals itself even with a NaN in it.
    fn eq(&self, other: &Values) -> bool {
        match (self, other) {
            (Values::UInt32(a), Values::UInt32(b)) => a == b,
            (Values::UInt64(a), Values::UInt64(b)) => a == b,
            (Values::Float64(a), Values::Float64(b)) => {
                a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
            }
            (Values::Boolean(a), Values::Boolean(b)) => a == b,
            (Values::Utf8(a), Values::Utf8(b)) => a == b,
            _ => false,
        }
    }
}

impl Values {
    pub fn data_type(&self) -> DataType {
        match self {
            Values::UInt32(_) => DataType::UInt32,
            Values::UInt64(_) => DataType::UInt64,
            Values::Float64(_) => DataType::Float64,
            Values::Boolean(_) => DataType::Boolean,
            Values::Utf8(_) => DataType::Utf8,
        }
    }

    pub fn len(&self) -> usize {
        match self {
            Values::UInt32(v) => v.len(),
            Values::UInt64(v) => v.len(),
            Values::Float64(v) => v.len(),
            Values::Boolean(v) => v.len(),
            Values::Utf8(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn empty(data_type: DataType) -> Values {
        match data_type {
            DataType::UInt32 => Values::UInt32(Vec::new()),
            DataType::UInt64 => Values::UInt64(Vec::new()),
            DataType::Float64 => Values::Float64(Vec::new()),
            DataType::Boolean => Values::Boolean(Vec::new()),
            DataType::Utf8 => Values::Utf8(Strings::default()),
        }
    }

    /// Appends rows `range` of `other`, of the same type.
    fn extend_from(&mut self, other: &Values, range: std::ops::Range<usize>) {
        match (self, other) {
            (Values::UInt32(a), Values::UInt32(b)) => a.extend_from_slice(&b[range]),
            (Values::UInt64(a), Values::UInt64(b)) => a.extend_from_slice(&b[range]),
            (Values::Float64(a), Values::Float64(b)) => a.extend_from_slice(&b[range]),
            (Values::Boolean(a), Values::Boolean(b)) => a.extend_from_slice(&b[range]),
            (Values::Utf8(a), Values::Utf8(b)) => range.for_each(|i| a.push(b.value(i))),
            (a, b) => unreachable!("appending {} to {}", b.data_type(), a.data_type()),
        }
    }

    /// The default value at every null of `valid`, so that equal columns have equal values.
    fn clear_nulls(&mut self, valid: &[bool]) {
        fn clear<T: Default>(v: &mut [T], valid: &[bool]) {
            for (x, _) in v.iter_mut().zip(valid).filter(|(_, ok)| !**ok) {
                *x = T::default();
            }
        }
        match self {
            Values::UInt32(v) => clear(v, valid),
            Values::UInt64(v) => clear(v, valid),
            Values::Float64(v) => clear(v, valid),
            Values::Boolean(v) => clear(v, valid),
            Values::Utf8(v) => {
                if v.iter().zip(valid).any(|(s, ok)| !ok && !s.is_empty()) {
                    *v = v
                        .iter()
                        .zip(valid)
                        .map(|(s, ok)| if *ok { s } else { "" })
                        .collect();
                }
            }
        }
    }
}

/// A type of the values a [`Column`] holds.
pub trait Element: Sized {
    /// `items` as a column's values.
    fn values(items: impl Iterator<Item = Self>) -> Values;
    /// The value a null row holds.
    fn null() -> Self;
}

macro_rules! element {
    ($t:ty, $variant:ident) => {
        impl Element for $t {
            fn values(items: impl Iterator<Item = $t>) -> Values {
                Values::$variant(items.collect())
            }
            fn null() -> $t {
                <$t>::default()
            }
        }
    };
}
element!(u32, UInt32);
element!(u64, UInt64);
element!(f64, Float64);
element!(bool, Boolean);

impl<'a> Element for &'a str {
    fn values(items: impl Iterator<Item = &'a str>) -> Values {
        Values::Utf8(items.collect())
    }
    fn null() -> &'a str {
        ""
    }
}

impl Element for String {
    fn values(items: impl Iterator<Item = String>) -> Values {
        let mut strings = Strings::default();
        items.for_each(|s| strings.push(&s));
        Values::Utf8(strings)
    }
    fn null() -> String {
        String::new()
    }
}

/// One column of a table: a value per row, and which rows are null.
#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    values: Values,
    /// Whether each row has a value; `None` when all do.
    valid: Option<Vec<bool>>,
}

impl Column {
    /// A column without nulls.
    pub fn new(values: Values) -> Column {
        Column {
            values,
            valid: None,
        }
    }

    /// A column with a null where `valid` is false (`valid` has a flag per value).
    pub fn with_nulls(mut values: Values, valid: Vec<bool>) -> Column {
        assert_eq!(values.len(), valid.len(), "a validity flag per value");
        if valid.iter().all(|ok| *ok) {
            return Column::new(values);
        }
        values.clear_nulls(&valid);
        Column {
            values,
            valid: Some(valid),
        }
    }

    /// The column of `items`, none null.
    pub fn from_values<T: Element>(items: impl IntoIterator<Item = T>) -> Column {
        Column::new(T::values(items.into_iter()))
    }

    /// The column of `items`, null where an item is `None`.
    pub fn from_options<T: Element>(items: impl IntoIterator<Item = Option<T>>) -> Column {
        let mut valid = Vec::new();
        let values = T::values(items.into_iter().map(|x| {
            valid.push(x.is_some());
            x.unwrap_or_else(T::null)
        }));
        Column::with_nulls(values, valid)
    }

    pub fn values(&self) -> &Values {
        &self.values
    }

    pub fn data_type(&self) -> DataType {
        self.values.data_type()
    }

    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Whether row `i` has a value.
    pub fn is_valid(&self, i: usize) -> bool {
        self.valid.as_ref().is_none_or(|v| v[i])
    }

    pub fn null_count(&self) -> usize {
        self.valid
            .as_ref()
            .map_or(0, |v| v.iter().filter(|ok| !**ok).count())
    }

    /// The values of a `u32` column (0 at nulls), `None` for another type.
    pub fn u32s(&self) -> Option<&[u32]> {
        match &self.values {
            Values::UInt32(v) => Some(v),
            _ => None,
        }
    }

    pub fn u64s(&self) -> Option<&[u64]> {
        match &self.values {
            Values::UInt64(v) => Some(v),
            _ => None,
        }
    }

    pub fn f64s(&self) -> Option<&[f64]> {
        match &self.values {
            Values::Float64(v) => Some(v),
            _ => None,
        }
    }

    pub fn bools(&self) -> Option<&[bool]> {
        match &self.values {
            Values::Boolean(v) => Some(v),
            _ => None,
        }
    }

    pub fn strs(&self) -> Option<&Strings> {
        match &self.values {
            Values::Utf8(v) => Some(v),
            _ => None,
        }
    }

    fn empty(data_type: DataType) -> Column {
        Column::new(Values::empty(data_type))
    }

    /// Appends rows `range` of `other`, a column of the same type.
    fn extend_from(&mut self, other: &Column, range: std::ops::Range<usize>) {
        let before = self.len();
        self.values.extend_from(&other.values, range.clone());
        if self.valid.is_some() || other.valid.is_some() {
            let valid = self.valid.get_or_insert_with(|| vec![true; before]);
            valid.extend(range.map(|i| other.is_valid(i)));
            if valid.iter().all(|ok| *ok) {
                self.valid = None;
            }
        }
    }

    /// Rows `start..start + len`.
    pub fn slice(&self, start: usize, len: usize) -> Column {
        let mut out = Column::empty(self.data_type());
        out.extend_from(self, start..start + len);
        out
    }
}

/// Rows of a schema's columns, all of one length.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    schema: SchemaRef,
    columns: Vec<Column>,
    rows: usize,
}

impl Table {
    /// `columns` as rows of `schema`: as many as it has fields, each of its field's type and
    /// of one length, with nulls only in nullable fields.
    pub fn new(schema: SchemaRef, columns: Vec<Column>) -> Result<Table> {
        if columns.len() != schema.fields.len() {
            return Err(general(format!(
                "{} columns for a schema of {}",
                columns.len(),
                schema.fields.len()
            )));
        }
        let rows = columns.first().map_or(0, Column::len);
        for (field, column) in schema.fields.iter().zip(&columns) {
            if column.data_type() != field.data_type {
                return Err(general(format!(
                    "column `{}` is of type {}, its field of {}",
                    field.name,
                    column.data_type(),
                    field.data_type
                )));
            }
            if column.len() != rows {
                return Err(general(format!(
                    "column `{}` has {} rows, the first column {rows}",
                    field.name,
                    column.len()
                )));
            }
            if !field.nullable && column.null_count() > 0 {
                return Err(general(format!(
                    "column `{}` is not nullable but has nulls",
                    field.name
                )));
            }
        }
        Ok(Table {
            schema,
            columns,
            rows,
        })
    }

    /// No rows of `schema`.
    pub fn empty(schema: SchemaRef) -> Table {
        let columns = schema
            .fields
            .iter()
            .map(|f| Column::empty(f.data_type))
            .collect();
        Table {
            schema,
            columns,
            rows: 0,
        }
    }

    /// The rows of `tables`, all of `schema`, one after the other.
    pub fn concat(schema: SchemaRef, tables: &[Table]) -> Result<Table> {
        let mut out = Table::empty(schema);
        for table in tables {
            out.append(table)?;
        }
        Ok(out)
    }

    /// Appends the rows of `other`, of the same schema.
    pub fn append(&mut self, other: &Table) -> Result<()> {
        self.append_rows(other, 0..other.rows)
    }

    fn append_rows(&mut self, other: &Table, range: std::ops::Range<usize>) -> Result<()> {
        if other.schema.fields != self.schema.fields {
            return Err(general("the tables have different schemas".to_string()));
        }
        for (column, from) in self.columns.iter_mut().zip(&other.columns) {
            column.extend_from(from, range.clone());
        }
        self.rows += range.len();
        Ok(())
    }

    /// Rows `start..start + len`.
    pub fn slice(&self, start: usize, len: usize) -> Table {
        Table {
            schema: self.schema.clone(),
            columns: self.columns.iter().map(|c| c.slice(start, len)).collect(),
            rows: len,
        }
    }

    pub fn schema(&self) -> &SchemaRef {
        &self.schema
    }

    pub fn num_rows(&self) -> usize {
        self.rows
    }

    pub fn num_columns(&self) -> usize {
        self.columns.len()
    }

    pub fn columns(&self) -> &[Column] {
        &self.columns
    }

    pub fn column(&self, i: usize) -> &Column {
        &self.columns[i]
    }

    pub fn column_by_name(&self, name: &str) -> Option<&Column> {
        self.schema.index_of(name).map(|i| &self.columns[i])
    }

    pub fn into_columns(self) -> Vec<Column> {
        self.columns
    }
}

fn general(message: String) -> ParquetError {
    ParquetError::General(message)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A column of every type, nullable and not: the fixture of these tests and of
    /// the `parquet` module's.
    pub(super) fn schema() -> SchemaRef {
        Arc::new(Schema::new(vec![
            Field::new("a", DataType::UInt32, false),
            Field::new("b", DataType::UInt64, true),
            Field::new("c", DataType::Float64, true),
            Field::new("d", DataType::Boolean, false),
            Field::new("e", DataType::Utf8, true),
            Field::new("f", DataType::Utf8, false),
        ]))
    }

    pub(super) fn table(rows: u32) -> Table {
        let n = 0..rows;
        Table::new(
            schema(),
            vec![
                Column::from_values(n.clone().map(|i| i.wrapping_mul(2_654_435_761))),
                Column::from_options(
                    n.clone()
                        .map(|i| (i % 3 != 0).then_some(u64::MAX - u64::from(i))),
                ),
                Column::from_options(
                    n.clone()
                        .map(|i| (i % 5 != 1).then_some(f64::from(i) / 7.0)),
                ),
                Column::from_values(n.clone().map(|i| i % 2 == 0)),
                Column::from_options(n.clone().map(|i| (i % 4 != 2).then(|| format!("é{i}")))),
                Column::from_values(n.map(|i| if i % 2 == 0 { "x" } else { "" })),
            ],
        )
        .unwrap()
    }

    #[test]
    fn concat_and_slice_keep_rows_and_nulls() {
        let t = table(50);
        let joined = Table::concat(schema(), &[t.slice(0, 20), t.slice(20, 30)]).unwrap();
        assert_eq!(joined, t);
        assert_eq!(t.slice(3, 1).column(1).null_count(), 1);
    }

    #[test]
    fn mismatched_columns_are_refused() {
        let columns = table(3).into_columns();
        let mut wrong_type = columns.clone();
        wrong_type[0] = Column::from_values([1u64, 2, 3]);
        assert!(Table::new(schema(), wrong_type).is_err());
        let mut short = columns.clone();
        short[5] = Column::from_values(["a"]);
        assert!(Table::new(schema(), short).is_err());
        let mut null_in_required = columns;
        null_in_required[0] = Column::from_options([Some(1u32), None, Some(3)]);
        assert!(Table::new(schema(), null_in_required).is_err());
    }
}
