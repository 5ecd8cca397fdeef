//! The case table as Parquet (the `parquet` crate's column writer, no Arrow):
//! one optional column per table column with its type, written in row
//! groups so memory stays bounded however many cases there are.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use parquet::basic::{LogicalType, Repetition, Type as Physical};
use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;

use crate::HostError;
use quadftc_campaign::row::{Cell, ColumnSpec, Kind};

/// Rows per row group: a few megabytes of cells.
const ROWS_PER_GROUP: usize = 8192;

/// A Parquet file being written.
pub struct Writer {
    path: PathBuf,
    file: SerializedFileWriter<File>,
    kinds: Vec<Kind>,
    rows: Vec<Vec<Cell>>,
}

fn failed(path: &Path) -> impl Fn(parquet::errors::ParquetError) -> HostError + '_ {
    move |e| HostError::Io { path: path.to_path_buf(), message: e.to_string() }
}

impl Writer {
    /// Creates `path` with one column per `columns` entry.
    pub fn create(path: &Path, columns: &[ColumnSpec]) -> Result<Writer, HostError> {
        let fields = columns
            .iter()
            .map(|column| {
                let (physical, logical) = match column.kind {
                    Kind::Int => (Physical::INT64, None),
                    Kind::Float => (Physical::DOUBLE, None),
                    Kind::Bool => (Physical::BOOLEAN, None),
                    Kind::Text => (Physical::BYTE_ARRAY, Some(LogicalType::String)),
                };
                Type::primitive_type_builder(&column.name, physical)
                    .with_repetition(Repetition::OPTIONAL)
                    .with_logical_type(logical)
                    .build()
                    .map(Arc::new)
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(failed(path))?;
        let schema = Arc::new(Type::group_type_builder("case").with_fields(fields).build().map_err(failed(path))?);
        let file =
            File::create(path).map_err(|e| HostError::Io { path: path.to_path_buf(), message: e.to_string() })?;
        // The writer's default names the crate's version; ours names the
        // table's producer, so a new parquet release does not change the bytes.
        let properties = WriterProperties::builder().set_created_by("quadftc sweep".to_string()).build();
        let file = SerializedFileWriter::new(file, schema, Arc::new(properties)).map_err(failed(path))?;
        Ok(Writer { path: path.to_path_buf(), file, kinds: columns.iter().map(|c| c.kind).collect(), rows: Vec::new() })
    }

    /// Adds one row.
    pub fn push(&mut self, cells: Vec<Cell>) -> Result<(), HostError> {
        self.rows.push(cells);
        if self.rows.len() == ROWS_PER_GROUP { self.write_group() } else { Ok(()) }
    }

    fn write_group(&mut self) -> Result<(), HostError> {
        let path = self.path.clone();
        let mut group = self.file.next_row_group().map_err(failed(&path))?;
        let mut index = 0;
        while let Some(mut column) = group.next_column().map_err(failed(&path))? {
            let cells = self.rows.iter().map(|row| &row[index]);
            let levels: Vec<i16> = cells.clone().map(|cell| i16::from(*cell != Cell::Null)).collect();
            let written = match self.kinds[index] {
                Kind::Int => {
                    let values: Vec<i64> =
                        cells.filter_map(|c| if let Cell::Int(x) = c { Some(*x) } else { None }).collect();
                    column.typed::<Int64Type>().write_batch(&values, Some(&levels), None)
                }
                Kind::Float => {
                    let values: Vec<f64> = cells.filter_map(Cell::as_f64).collect();
                    column.typed::<DoubleType>().write_batch(&values, Some(&levels), None)
                }
                Kind::Bool => {
                    let values: Vec<bool> =
                        cells.filter_map(|c| if let Cell::Bool(b) = c { Some(*b) } else { None }).collect();
                    column.typed::<BoolType>().write_batch(&values, Some(&levels), None)
                }
                Kind::Text => {
                    let values: Vec<ByteArray> = cells
                        .filter_map(|c| if let Cell::Text(t) = c { Some(ByteArray::from(t.as_str())) } else { None })
                        .collect();
                    column.typed::<ByteArrayType>().write_batch(&values, Some(&levels), None)
                }
            };
            written.map_err(failed(&path))?;
            column.close().map_err(failed(&path))?;
            index += 1;
        }
        group.close().map_err(failed(&path))?;
        self.rows.clear();
        Ok(())
    }

    /// Writes the last row group and the footer.
    pub fn close(mut self) -> Result<(), HostError> {
        if !self.rows.is_empty() {
            self.write_group()?;
        }
        let path = self.path.clone();
        self.file.close().map_err(failed(&path))?;
        Ok(())
    }
}
