//! The tables of [`super`] as Parquet files (SPEC §5's measures), written and read through
//! parquet's own low-level API, so that the crate compiles without Arrow (its arrays, kernels
//! and IPC took most of a clean build's critical path).
//!
//! The files keep the Parquet types Arrow's writer gave each column, so that pyarrow, polars
//! and DuckDB read the same column types as before: `u32` as INT32 annotated INTEGER(32,
//! unsigned), `u64` as INT64 INTEGER(64, unsigned), text as BYTE_ARRAY STRING, BOOLEAN,
//! DOUBLE; a nullable column OPTIONAL (definition level 1 where a value is present), the
//! others REQUIRED. Files written by Arrow's writer (which adds an `ARROW:schema` footer key
//! that this reader does not need) read the same.
//!
//! To write: [`write`] the tables of one schema (or a [`Writer`] for a file written table by
//! table; [`to_bytes`] for a file in memory). To read: [`Reader::open`] and
//! [`Reader::read_all`], or [`Reader::read_row_group`] a row group at a time.

use std::io::Write;
use std::sync::Arc;

use bytes::Bytes;
use parquet::basic::{LogicalType, Repetition, Type as PhysicalType};
use parquet::column::reader::{ColumnReader, ColumnReaderImpl};
use parquet::column::writer::ColumnWriter;
use parquet::data_type::{ByteArray, DataType as ParquetDataType};
use parquet::errors::Result;
use parquet::file::properties::WriterProperties;
use parquet::file::reader::{ChunkReader, FileReader, RowGroupReader, SerializedFileReader};
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::{ColumnDescriptor, Type};

use super::{
    general, Column, DataType, Field, KeyValue, Schema, SchemaRef, Strings, Table, Values,
};

/// The Parquet schema of `schema`, with the types Arrow's writer gave its columns.
pub fn parquet_schema(schema: &Schema) -> Result<Type> {
    let fields = schema
        .fields
        .iter()
        .map(|f| {
            let (physical, logical) = match f.data_type {
                DataType::UInt32 => (PhysicalType::INT32, Some(LogicalType::integer(32, false))),
                DataType::UInt64 => (PhysicalType::INT64, Some(LogicalType::integer(64, false))),
                DataType::Float64 => (PhysicalType::DOUBLE, None),
                DataType::Boolean => (PhysicalType::BOOLEAN, None),
                DataType::Utf8 => (PhysicalType::BYTE_ARRAY, Some(LogicalType::String)),
            };
            let repetition = if f.nullable {
                Repetition::OPTIONAL
            } else {
                Repetition::REQUIRED
            };
            Type::primitive_type_builder(&f.name, physical)
                .with_repetition(repetition)
                .with_logical_type(logical)
                .build()
                .map(Arc::new)
        })
        .collect::<Result<Vec<_>>>()?;
    Type::group_type_builder("schema")
        .with_fields(fields)
        .build()
}

/// The type of a file's column, from its Parquet type; an error for a type this crate does
/// not write (nested columns included).
fn field_of(column: &ColumnDescriptor) -> Result<Field> {
    let name = column.path().string();
    let unsigned = |bits: i8| {
        matches!(column.logical_type_ref(),
            Some(LogicalType::Integer(t)) if t.bit_width == bits && !t.is_signed)
    };
    let string = matches!(column.logical_type_ref(), Some(LogicalType::String))
        || column.converted_type() == parquet::basic::ConvertedType::UTF8;
    let data_type = match column.physical_type() {
        PhysicalType::INT32 if unsigned(32) => DataType::UInt32,
        PhysicalType::INT64 if unsigned(64) => DataType::UInt64,
        PhysicalType::DOUBLE => DataType::Float64,
        PhysicalType::BOOLEAN => DataType::Boolean,
        PhysicalType::BYTE_ARRAY if string => DataType::Utf8,
        other => {
            return Err(general(format!(
                "column `{name}` is of Parquet type {other} ({:?}), which tics does not write",
                column.logical_type_ref()
            )))
        }
    };
    if column.max_rep_level() > 0 || column.path().parts().len() > 1 {
        return Err(general(format!(
            "column `{name}` is nested, which tics does not write"
        )));
    }
    Ok(Field::new(name, data_type, column.max_def_level() > 0))
}

/// Writes tables of one schema to a Parquet file, in row groups of the properties' maximum
/// row count (the last one shorter), as Arrow's writer cut them: however the rows come in
/// tables, the file is the same.
pub struct Writer<W: Write + Send> {
    inner: SerializedFileWriter<W>,
    schema: SchemaRef,
    /// Rows not yet written, fewer than a row group.
    pending: Table,
    row_group_rows: usize,
}

impl<W: Write + Send> Writer<W> {
    pub fn new(sink: W, schema: SchemaRef, properties: WriterProperties) -> Result<Self> {
        let row_group_rows = properties
            .max_row_group_row_count()
            .unwrap_or(usize::MAX)
            .max(1);
        let parquet = Arc::new(parquet_schema(&schema)?);
        Ok(Writer {
            inner: SerializedFileWriter::new(sink, parquet, Arc::new(properties))?,
            pending: Table::empty(schema.clone()),
            schema,
            row_group_rows,
        })
    }

    /// Adds the rows of `table`, of the writer's schema.
    pub fn write(&mut self, table: &Table) -> Result<()> {
        if table.schema.fields != self.schema.fields {
            return Err(general(
                "a table of another schema than the file's".to_string(),
            ));
        }
        let mut start = 0;
        while start < table.rows {
            let take = (self.row_group_rows - self.pending.rows).min(table.rows - start);
            if self.pending.rows == 0 && take == self.row_group_rows {
                // A whole row group of this table: written without a copy.
                if take == table.rows {
                    self.write_row_group(table)?;
                } else {
                    self.write_row_group(&table.slice(start, take))?;
                }
            } else {
                self.pending.append_rows(table, start..start + take)?;
                if self.pending.rows == self.row_group_rows {
                    let full =
                        std::mem::replace(&mut self.pending, Table::empty(self.schema.clone()));
                    self.write_row_group(&full)?;
                }
            }
            start += take;
        }
        Ok(())
    }

    fn write_row_group(&mut self, table: &Table) -> Result<()> {
        let mut group = self.inner.next_row_group()?;
        for column in &table.columns {
            let mut writer = group
                .next_column()?
                .ok_or_else(|| general("more columns than the schema".to_string()))?;
            write_column(writer.untyped(), column)?;
            writer.close()?;
        }
        group.close()?;
        Ok(())
    }

    /// Writes the rows still pending and the footer, and hands back the sink.
    pub fn close(mut self) -> Result<W> {
        if self.pending.rows > 0 {
            let rest = std::mem::replace(&mut self.pending, Table::empty(self.schema.clone()));
            self.write_row_group(&rest)?;
        }
        self.inner.into_inner()
    }
}

/// Writes `column` into a column chunk: the values present, and a definition level per row
/// for a nullable one.
fn write_column(writer: &mut ColumnWriter<'_>, column: &Column) -> Result<()> {
    let levels: Option<Vec<i16>> = column
        .valid
        .as_ref()
        .map(|v| v.iter().map(|&ok| i16::from(ok)).collect());
    let present = |i: &usize| column.is_valid(*i);
    let rows = 0..column.len();
    let defs = levels.as_deref();
    // A REQUIRED column takes no levels; an OPTIONAL one without nulls all ones.
    let ones;
    let defs = match (defs, writer_is_optional(writer)) {
        (None, true) => {
            ones = vec![1i16; column.len()];
            Some(ones.as_slice())
        }
        (defs, _) => defs,
    };
    let written = match (writer, &column.values) {
        (ColumnWriter::Int32ColumnWriter(w), Values::UInt32(v)) => {
            let v: Vec<i32> = rows.filter(present).map(|i| v[i] as i32).collect();
            w.write_batch(&v, defs, None)?
        }
        (ColumnWriter::Int64ColumnWriter(w), Values::UInt64(v)) => {
            let v: Vec<i64> = rows.filter(present).map(|i| v[i] as i64).collect();
            w.write_batch(&v, defs, None)?
        }
        (ColumnWriter::DoubleColumnWriter(w), Values::Float64(v)) => {
            let v: Vec<f64> = rows.filter(present).map(|i| v[i]).collect();
            w.write_batch(&v, defs, None)?
        }
        (ColumnWriter::BoolColumnWriter(w), Values::Boolean(v)) => {
            let v: Vec<bool> = rows.filter(present).map(|i| v[i]).collect();
            w.write_batch(&v, defs, None)?
        }
        (ColumnWriter::ByteArrayColumnWriter(w), Values::Utf8(s)) => {
            // One buffer, sliced: no allocation per value.
            let text = Bytes::from(s.text.clone().into_bytes());
            let v: Vec<ByteArray> = rows
                .filter(present)
                .map(|i| ByteArray::from(text.slice(s.range(i))))
                .collect();
            w.write_batch(&v, defs, None)?
        }
        _ => {
            return Err(general(
                "a column of another type than its field".to_string(),
            ))
        }
    };
    debug_assert_eq!(written, column.len() - column.null_count());
    Ok(())
}

fn writer_is_optional(writer: &ColumnWriter<'_>) -> bool {
    let max_def = match writer {
        ColumnWriter::BoolColumnWriter(w) => w.get_descriptor().max_def_level(),
        ColumnWriter::Int32ColumnWriter(w) => w.get_descriptor().max_def_level(),
        ColumnWriter::Int64ColumnWriter(w) => w.get_descriptor().max_def_level(),
        ColumnWriter::Int96ColumnWriter(w) => w.get_descriptor().max_def_level(),
        ColumnWriter::FloatColumnWriter(w) => w.get_descriptor().max_def_level(),
        ColumnWriter::DoubleColumnWriter(w) => w.get_descriptor().max_def_level(),
        ColumnWriter::ByteArrayColumnWriter(w) => w.get_descriptor().max_def_level(),
        ColumnWriter::FixedLenByteArrayColumnWriter(w) => w.get_descriptor().max_def_level(),
    };
    max_def > 0
}

/// Writes `tables` (each of `schema`) as one Parquet file to `sink`, with `properties`
/// (their key-value metadata goes in the footer); returns the sink.
pub fn write<W: Write + Send>(
    sink: W,
    schema: SchemaRef,
    tables: &[Table],
    properties: WriterProperties,
) -> Result<W> {
    let mut writer = Writer::new(sink, schema, properties)?;
    for table in tables {
        writer.write(table)?;
    }
    writer.close()
}

/// `table` as the bytes of a Parquet file with parquet's default properties (no compression,
/// dictionaries) and `metadata` in its footer: how the Python module hands tables over.
pub fn to_bytes(table: &Table, metadata: Vec<KeyValue>) -> Result<Vec<u8>> {
    let properties = WriterProperties::builder()
        .set_key_value_metadata((!metadata.is_empty()).then_some(metadata))
        .build();
    write(
        Vec::new(),
        table.schema.clone(),
        std::slice::from_ref(table),
        properties,
    )
}

/// A Parquet file of the types this crate writes, read row group by row group.
pub struct Reader<R: ChunkReader + 'static> {
    inner: SerializedFileReader<R>,
    schema: SchemaRef,
}

impl<R: ChunkReader + 'static> Reader<R> {
    /// Reads the footer of `file`; an error when it is not Parquet or has a column of a type
    /// [`DataType`] does not have.
    pub fn open(file: R) -> Result<Self> {
        let inner = SerializedFileReader::new(file)?;
        let descr = inner.metadata().file_metadata().schema_descr();
        let fields = descr
            .columns()
            .iter()
            .map(|c| field_of(c))
            .collect::<Result<Vec<_>>>()?;
        Ok(Reader {
            inner,
            schema: Arc::new(Schema::new(fields)),
        })
    }

    pub fn schema(&self) -> &SchemaRef {
        &self.schema
    }

    /// The footer's key-value metadata.
    pub fn key_value_metadata(&self) -> &[KeyValue] {
        self.inner
            .metadata()
            .file_metadata()
            .key_value_metadata()
            .map_or(&[], Vec::as_slice)
    }

    pub fn num_rows(&self) -> u64 {
        u64::try_from(self.inner.metadata().file_metadata().num_rows()).unwrap_or(0)
    }

    pub fn num_row_groups(&self) -> usize {
        self.inner.num_row_groups()
    }

    /// The rows of row group `i`.
    pub fn read_row_group(&self, i: usize) -> Result<Table> {
        let group = self.inner.get_row_group(i)?;
        let rows = usize::try_from(group.metadata().num_rows())
            .map_err(|_| general(format!("row group {i} has a negative row count")))?;
        let columns = self
            .schema
            .fields
            .iter()
            .enumerate()
            .map(|(c, field)| read_column(group.as_ref(), c, field, rows))
            .collect::<Result<Vec<_>>>()?;
        Table::new(self.schema.clone(), columns)
    }

    /// Every row of the file.
    pub fn read_all(&self) -> Result<Table> {
        let mut table = Table::empty(self.schema.clone());
        for i in 0..self.num_row_groups() {
            let group = self.read_row_group(i)?;
            if table.rows == 0 {
                table = group;
            } else {
                table.append(&group)?;
            }
        }
        Ok(table)
    }
}

/// Reads column `c` of `group`, `rows` rows of `field`'s type.
fn read_column(group: &dyn RowGroupReader, c: usize, field: &Field, rows: usize) -> Result<Column> {
    let chunk = group.get_column_reader(c)?;
    let bad = || general(format!("column `{}` does not hold its type", field.name));
    let (values, levels) = match (chunk, field.data_type) {
        (ColumnReader::Int32ColumnReader(r), DataType::UInt32) => {
            let (v, levels) = read_chunk(r, field, rows)?;
            let v = spread(v.into_iter().map(|x| x as u32), &levels, rows);
            (Values::UInt32(v), levels)
        }
        (ColumnReader::Int64ColumnReader(r), DataType::UInt64) => {
            let (v, levels) = read_chunk(r, field, rows)?;
            let v = spread(v.into_iter().map(|x| x as u64), &levels, rows);
            (Values::UInt64(v), levels)
        }
        (ColumnReader::DoubleColumnReader(r), DataType::Float64) => {
            let (v, levels) = read_chunk(r, field, rows)?;
            (
                Values::Float64(spread(v.into_iter(), &levels, rows)),
                levels,
            )
        }
        (ColumnReader::BoolColumnReader(r), DataType::Boolean) => {
            let (v, levels) = read_chunk(r, field, rows)?;
            (
                Values::Boolean(spread(v.into_iter(), &levels, rows)),
                levels,
            )
        }
        (ColumnReader::ByteArrayColumnReader(r), DataType::Utf8) => {
            let (v, levels) = read_chunk(r, field, rows)?;
            let mut present = v.iter();
            let mut strings = Strings::default();
            for i in 0..rows {
                if levels.as_ref().is_none_or(|l| l[i] > 0) {
                    let bytes = present.next().ok_or_else(bad)?;
                    let text = std::str::from_utf8(bytes.data()).map_err(|_| {
                        general(format!(
                            "column `{}` holds text that is not UTF-8",
                            field.name
                        ))
                    })?;
                    strings.push(text);
                } else {
                    strings.push("");
                }
            }
            (Values::Utf8(strings), levels)
        }
        _ => return Err(bad()),
    };
    Ok(match levels {
        Some(levels) => Column::with_nulls(values, levels.iter().map(|&l| l > 0).collect()),
        None => Column::new(values),
    })
}

/// The `rows` values of a chunk from its present values and definition levels: the type's
/// default at a null.
fn spread<T: Default>(
    present: impl Iterator<Item = T>,
    levels: &Option<Vec<i16>>,
    rows: usize,
) -> Vec<T> {
    match levels {
        None => present.collect(),
        Some(levels) => {
            let mut present = present;
            let mut out = Vec::with_capacity(rows);
            for &l in levels {
                out.push(if l > 0 {
                    present.next().unwrap_or_default()
                } else {
                    T::default()
                });
            }
            out
        }
    }
}

/// A column chunk as read: its present values, and its definition levels when nullable.
type Chunk<T> = (Vec<T>, Option<Vec<i16>>);

/// A column chunk's present values, and its definition levels when the column is nullable;
/// an error unless it holds exactly `rows` rows.
fn read_chunk<T: ParquetDataType>(
    mut reader: ColumnReaderImpl<T>,
    field: &Field,
    rows: usize,
) -> Result<Chunk<T::T>> {
    let mut values = Vec::with_capacity(rows);
    let mut levels = field.nullable.then(|| Vec::with_capacity(rows));
    let mut read = 0;
    while read < rows {
        let (records, _, _) =
            reader.read_records(rows - read, levels.as_mut(), None, &mut values)?;
        if records == 0 {
            break;
        }
        read += records;
    }
    let present = levels
        .as_ref()
        .map_or(read, |l| l.iter().filter(|&&l| l > 0).count());
    if read != rows || values.len() != present {
        return Err(general(format!(
            "column `{}` holds {read} of its row group's {rows} rows",
            field.name
        )));
    }
    Ok((values, levels))
}

#[cfg(test)]
mod tests {
    use super::super::tests::{schema, table};
    use super::*;

    fn round_trip(tables: &[Table], row_group_rows: usize) -> (Table, usize, Vec<KeyValue>) {
        let props = WriterProperties::builder()
            .set_max_row_group_row_count(Some(row_group_rows))
            .set_key_value_metadata(Some(vec![KeyValue::new("k".into(), "v".to_string())]))
            .build();
        let bytes = write(Vec::new(), schema(), tables, props).unwrap();
        let reader = Reader::open(Bytes::from(bytes)).unwrap();
        assert_eq!(reader.schema(), &schema());
        let kv = reader.key_value_metadata().to_vec();
        (reader.read_all().unwrap(), reader.num_row_groups(), kv)
    }

    #[test]
    fn tables_read_back_as_written_with_nulls_extremes_and_metadata() {
        let t = table(1000);
        let (back, groups, kv) = round_trip(std::slice::from_ref(&t), 300);
        assert_eq!(back, t);
        assert_eq!(groups, 4);
        assert_eq!(kv, vec![KeyValue::new("k".into(), "v".to_string())]);
        assert_eq!(
            back.column_by_name("b").unwrap().u64s().unwrap()[1],
            u64::MAX - 1
        );
        assert!(!back.column_by_name("b").unwrap().is_valid(0));
        assert_eq!(
            back.column_by_name("e").unwrap().strs().unwrap().value(1),
            "é1"
        );
    }

    #[test]
    fn row_groups_do_not_depend_on_how_the_rows_came() {
        let t = table(700);
        let pieces = [
            t.slice(0, 1),
            t.slice(1, 350),
            t.slice(351, 0),
            t.slice(351, 349),
        ];
        let (back, groups, _) = round_trip(&pieces, 256);
        assert_eq!(back, t);
        assert_eq!(groups, 3);
        let (_, groups, _) = round_trip(&[], 256);
        assert_eq!(groups, 0);
    }
}
