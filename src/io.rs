//! Arrow IPC files: written under a temporary name and renamed when complete,
//! so a reader never sees a truncated file under the final name.

use arrow_array::{ArrayRef, Float64Array, RecordBatch};
use arrow_ipc::writer::FileWriter;
use arrow_schema::{ArrowError, DataType, Field, Schema, SchemaRef};
use std::collections::HashMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Errors while writing or reading results files.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: {source}")]
    Arrow { path: String, source: ArrowError },
    #[error("{path}: {reason}")]
    Invalid { path: String, reason: String },
}

impl IoError {
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        IoError::Io { path: path.display().to_string(), source }
    }
    pub fn arrow(path: &Path, source: ArrowError) -> Self {
        IoError::Arrow { path: path.display().to_string(), source }
    }
    pub fn invalid(path: &Path, reason: impl Into<String>) -> Self {
        IoError::Invalid { path: path.display().to_string(), reason: reason.into() }
    }
}

/// The temporary name a file is written under before it is renamed.
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.partial-{}", std::process::id()))
}

/// An Arrow IPC file being written: batches go to a temporary file, which
/// [`ArrowFileWriter::finish`] renames into place. Dropped unfinished (an
/// error, a panic, an interrupted run) it removes the temporary file.
pub struct ArrowFileWriter {
    final_path: PathBuf,
    tmp_path: PathBuf,
    writer: Option<FileWriter<BufWriter<File>>>,
    schema: SchemaRef,
}

impl ArrowFileWriter {
    pub fn create(path: &Path, schema: SchemaRef) -> Result<Self, IoError> {
        let tmp_path = temporary_path(path);
        let file = File::create(&tmp_path).map_err(|e| IoError::io(path, e))?;
        crate::io::register_partial(&tmp_path);
        let writer = FileWriter::try_new(BufWriter::new(file), &schema).map_err(|e| IoError::arrow(path, e))?;
        Ok(Self { final_path: path.to_path_buf(), tmp_path, writer: Some(writer), schema })
    }

    pub fn schema(&self) -> &SchemaRef {
        &self.schema
    }

    /// The name the file will have once finished.
    pub fn path(&self) -> &Path {
        &self.final_path
    }

    pub fn write(&mut self, batch: &RecordBatch) -> Result<(), IoError> {
        let w = self.writer.as_mut().expect("not finished");
        w.write(batch).map_err(|e| IoError::arrow(&self.final_path, e))
    }

    /// Adds footer metadata (written by [`Self::finish`]).
    pub fn write_metadata(&mut self, key: &str, value: &str) {
        self.writer.as_mut().expect("not finished").write_metadata(key, value);
    }

    /// Writes the footer, flushes, and renames into place.
    pub fn finish(self) -> Result<PathBuf, IoError> {
        let path = self.final_path.clone();
        self.finish_as(&path)
    }

    /// Like [`Self::finish`], under another final name (an incomplete run's
    /// completed batches go to `NAME.incomplete.arrow`, never to `NAME`).
    pub fn finish_as(mut self, final_path: &Path) -> Result<PathBuf, IoError> {
        self.final_path = final_path.to_path_buf();
        let mut w = self.writer.take().expect("not finished");
        w.finish().map_err(|e| IoError::arrow(&self.final_path, e))?;
        let file = w.into_inner().map_err(|e| IoError::arrow(&self.final_path, e))?;
        let file = file.into_inner().map_err(|e| IoError::io(&self.final_path, e.into_error()))?;
        file.sync_all().map_err(|e| IoError::io(&self.final_path, e))?;
        std::fs::rename(&self.tmp_path, &self.final_path).map_err(|e| IoError::io(&self.final_path, e))?;
        unregister_partial(&self.tmp_path);
        Ok(self.final_path.clone())
    }
}

impl Drop for ArrowFileWriter {
    fn drop(&mut self) {
        if self.writer.is_some() {
            let _ = std::fs::remove_file(&self.tmp_path);
            unregister_partial(&self.tmp_path);
        }
    }
}

static PARTIAL_FILES: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// Remembers a temporary file so that an interrupt handler can remove it.
pub fn register_partial(path: &Path) {
    if let Ok(mut v) = PARTIAL_FILES.lock() {
        v.push(path.to_path_buf());
    }
}

fn unregister_partial(path: &Path) {
    if let Ok(mut v) = PARTIAL_FILES.lock() {
        v.retain(|p| p != path);
    }
}

/// Removes every temporary file still being written (for Ctrl-C).
pub fn remove_partial_files() {
    if let Ok(v) = PARTIAL_FILES.lock() {
        for p in v.iter() {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// Writes a table of f64 columns with file metadata, in one batch.
pub fn write_f64_table(path: &Path, names: &[&str], columns: &[Vec<f64>], metadata: &[(String, String)]) -> Result<PathBuf, IoError> {
    let fields: Vec<Field> = names.iter().map(|n| Field::new(*n, DataType::Float64, true)).collect();
    let schema = Arc::new(Schema::new(fields));
    let arrays: Vec<ArrayRef> = columns
        .iter()
        .map(|c| Arc::new(Float64Array::from_iter(c.iter().map(|v| if v.is_nan() { None } else { Some(*v) }))) as ArrayRef)
        .collect();
    let batch = RecordBatch::try_new(schema.clone(), arrays).map_err(|e| IoError::arrow(path, e))?;
    let mut w = ArrowFileWriter::create(path, schema)?;
    w.write(&batch)?;
    for (k, v) in metadata {
        w.write_metadata(k, v);
    }
    w.finish()
}

/// Reads every batch and the footer metadata of an Arrow IPC file.
pub fn read_arrow_file(path: &Path) -> Result<(SchemaRef, Vec<RecordBatch>, HashMap<String, String>), IoError> {
    let file = File::open(path).map_err(|e| IoError::io(path, e))?;
    let reader = arrow_ipc::reader::FileReader::try_new(std::io::BufReader::new(file), None)
        .map_err(|e| IoError::invalid(path, format!("not an Arrow IPC file ({e})")))?;
    let schema = reader.schema();
    let metadata = reader.custom_metadata().clone();
    let mut batches = Vec::new();
    for b in reader {
        batches.push(b.map_err(|e| IoError::arrow(path, e))?);
    }
    Ok((schema, batches, metadata))
}
