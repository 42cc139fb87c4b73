//! `rled._rled`: the extension module under the Python package `rled`
//! (`rled/__init__.py` is the API; this is what it calls).
//!
//! - [`run`] runs a command of the command line in this process
//!   (`rled::cli::embedded`) on a thread of its own, while the calling
//!   thread waits without the GIL: other Python threads keep running. Every
//!   100 ms the waiting thread takes the GIL back, for Python's signal
//!   handlers (Ctrl-C raises `KeyboardInterrupt` there, and the command is
//!   stopped within milliseconds) and the progress callback.
//! - [`read_table`] reads a file rled wrote (checksums checked) into a
//!   [`Stream`], which hands its record batches to Python through the Arrow
//!   C stream interface (`__arrow_c_stream__`), without copying a buffer.
//! - [`write_table`] takes any object with `__arrow_c_stream__` (a pyarrow
//!   or polars table) and writes it as a file rled reads.
//! - [`load_scenario`] and [`scenario_with`]: scenarios as the command line
//!   reads them, and with keys set.

use arrow_array::ffi_stream::{ArrowArrayStreamReader, FFI_ArrowArrayStream};
use arrow_array::{RecordBatch, RecordBatchIterator, RecordBatchReader};
use arrow_schema::SchemaRef;
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyCapsule, PyDict, PyTuple};
use rled::cli::embedded::{self, Failure, ScenarioText, Session};
use std::ffi::CString;
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::Duration;

/// How often the waiting thread looks at Python's signals and the progress.
const POLL: Duration = Duration::from_millis(100);

/// The stack of the thread a command runs on: reserved address space, of
/// which only the pages touched become memory.
const WORKER_STACK_BYTES: usize = 32 << 20;

/// A failure as the Python exception its kind calls for: bad input is a
/// `ValueError`; a failed run, a missing GPU adapter or a bug a
/// `RuntimeError`; a stop a `KeyboardInterrupt`.
fn to_python(f: Failure) -> PyErr {
    match f {
        Failure::Usage(m) => PyValueError::new_err(m),
        Failure::Run(m) | Failure::Unavailable(m) => PyRuntimeError::new_err(m),
        Failure::Cancelled(m) => PyKeyboardInterrupt::new_err(m),
        Failure::Panic(_) => PyRuntimeError::new_err(f.to_string()),
    }
}

/// Runs `rled ARGS…` and returns (exit status, standard output, messages).
/// `progress(done, total)` is called about every 100 ms while a sweep or a
/// search counts arms, and once at the end.
#[pyfunction]
#[pyo3(signature = (args, progress=None))]
fn run(py: Python<'_>, args: Vec<String>, progress: Option<Py<PyAny>>) -> PyResult<(u8, String, Vec<String>)> {
    let session = Session::new();
    let (done, mut finished) = mpsc::channel();
    let worker = {
        let session = session.clone();
        std::thread::Builder::new()
            .name("rled".into())
            // The command line's main thread has 8 MiB; a 6-axis arm's lane
            // group needs more than the 2 MiB a spawned thread gets in an
            // unoptimized build (as rled's own worker pools, cli/sweep.rs).
            .stack_size(WORKER_STACK_BYTES)
            .spawn(move || {
                let result = embedded::run(&args, &session);
                let _ = done.send(());
                result
            })
            .map_err(|e| PyRuntimeError::new_err(format!("cannot start rled's thread: {e}")))?
    };
    let mut last = None;
    let report = |py: Python<'_>, last: &mut Option<(u64, u64)>| -> PyResult<()> {
        if let (Some(cb), Some(now)) = (&progress, session.progress()) {
            if *last != Some(now) {
                *last = Some(now);
                cb.call1(py, now)?;
            }
        }
        Ok(())
    };
    loop {
        // The receiver is not Sync: it goes into the GIL-free closure and back.
        let (receiver, over) = py.detach(move || {
            // Disconnected too: the thread is gone, whatever it said.
            let over = !matches!(finished.recv_timeout(POLL), Err(mpsc::RecvTimeoutError::Timeout));
            (finished, over)
        });
        finished = receiver;
        if over {
            break;
        }
        // Python's own handlers run here: Ctrl-C comes back as an error.
        let interrupted = py.check_signals().and_then(|()| report(py, &mut last));
        if let Err(e) = interrupted {
            session.cancel();
            let result = py.detach(|| worker.join());
            return match result {
                // It finished before it saw the stop: still the stop the user asked for.
                Ok(Ok(_)) | Ok(Err(Failure::Cancelled(_))) => Err(e),
                Ok(Err(other)) => Err(to_python(other)),
                Err(_) => Err(PyRuntimeError::new_err("rled's thread panicked")),
            };
        }
    }
    let result = py.detach(|| worker.join()).map_err(|_| PyRuntimeError::new_err("rled's thread panicked"))?;
    let status = result.map_err(to_python)?;
    report(py, &mut last)?;
    Ok((status, session.stdout(), session.messages()))
}

/// Record batches with their schema, handed to Python once through the
/// Arrow C stream interface.
#[pyclass(module = "rled._rled", name = "ArrowStream")]
struct Stream {
    contents: Option<(SchemaRef, Vec<RecordBatch>)>,
}

#[pymethods]
impl Stream {
    /// The address of column `name`'s value buffer in the first batch, as
    /// rled allocated it (None when there is no such column or batch): a
    /// consumer that did not copy sees the same address.
    fn value_buffer_address(&self, name: &str) -> Option<usize> {
        let (schema, batches) = self.contents.as_ref()?;
        let column = batches.first()?.column(schema.index_of(name).ok()?);
        let data = column.to_data();
        data.buffers().first().map(|b| b.as_ptr() as usize + data.offset() * column.data_type().primitive_width().unwrap_or(0))
    }

    /// The Arrow PyCapsule interface: a capsule named `arrow_array_stream`
    /// holding the batches (once; a second call raises). A requested
    /// schema is ignored, as the interface allows: the columns are the
    /// file's.
    #[pyo3(signature = (requested_schema=None))]
    fn __arrow_c_stream__<'py>(&mut self, py: Python<'py>, requested_schema: Option<Py<PyAny>>) -> PyResult<Bound<'py, PyCapsule>> {
        let _ = requested_schema;
        let (schema, batches) = self.contents.take().ok_or_else(|| PyRuntimeError::new_err("this stream was read already"))?;
        let reader: Box<dyn RecordBatchReader + Send> = Box::new(RecordBatchIterator::new(batches.into_iter().map(Ok), schema));
        let stream = FFI_ArrowArrayStream::new(reader);
        // The consumer moves the stream out (leaving it released); dropping
        // the capsule releases one nobody took.
        PyCapsule::new(py, stream, Some(CString::new("arrow_array_stream").expect("no NUL")))
    }
}

/// A file rled wrote, read with its checksums checked, as a stream of its
/// record batches with the file's metadata in the schema.
#[pyfunction]
fn read_table(py: Python<'_>, path: PathBuf) -> PyResult<Stream> {
    let contents = py.detach(|| embedded::read_arrow(&path)).map_err(to_python)?;
    Ok(Stream { contents: Some(contents) })
}

/// Writes `table` (anything with `__arrow_c_stream__`) to `path` as rled
/// writes its files: checksums in every message, atomically.
#[pyfunction]
#[pyo3(signature = (table, path, force=false))]
fn write_table(py: Python<'_>, table: &Bound<'_, PyAny>, path: PathBuf, force: bool) -> PyResult<()> {
    if !table.hasattr("__arrow_c_stream__")? {
        return Err(PyTypeError::new_err("expected a table with __arrow_c_stream__ (a pyarrow.Table, a polars.DataFrame)"));
    }
    let capsule = table.call_method0("__arrow_c_stream__")?;
    let capsule = capsule.cast::<PyCapsule>().map_err(|_| PyTypeError::new_err("__arrow_c_stream__ did not return a capsule"))?;
    let name = c"arrow_array_stream";
    // SAFETY: a capsule of this name holds an FFI_ArrowArrayStream (the
    // interface's contract); from_raw moves it out and leaves it released.
    let reader = unsafe {
        let pointer = pyo3::ffi::PyCapsule_GetPointer(capsule.as_ptr(), name.as_ptr()) as *mut FFI_ArrowArrayStream;
        if pointer.is_null() {
            return Err(PyErr::fetch(py));
        }
        ArrowArrayStreamReader::from_raw(pointer)
    }
    .map_err(|e| PyValueError::new_err(format!("reading the table's stream: {e}")))?;
    let schema = reader.schema();
    let batches = reader.collect::<Result<Vec<_>, _>>().map_err(|e| PyValueError::new_err(format!("reading the table's stream: {e}")))?;
    py.detach(|| embedded::write_arrow(&path, schema, &batches, force)).map_err(to_python)
}

/// A scenario as a tuple: (name, text, path, folder, builtin).
type ScenarioTuple = (String, String, Option<PathBuf>, Option<PathBuf>, bool);

fn tuple(s: ScenarioText) -> ScenarioTuple {
    (s.name, s.text, s.path, s.folder, s.builtin)
}

/// The scenario a file or a built-in name gives, validated as the command
/// line validates it.
#[pyfunction]
fn load_scenario(source: &str) -> PyResult<ScenarioTuple> {
    embedded::load_scenario(source).map(tuple).map_err(to_python)
}

/// A scenario from its TOML text, a relative `arm.urdf` starting from
/// `folder`.
#[pyfunction]
fn scenario_from_text(text: &str, folder: PathBuf) -> PyResult<ScenarioTuple> {
    embedded::scenario_from_text(text, &folder).map(tuple).map_err(to_python)
}

/// A Python value as TOML.
fn toml_value(key: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    use pyo3::types::{PyBool, PyFloat, PyInt, PyList, PyString};
    if v.is_instance_of::<PyBool>() {
        Ok(toml::Value::Boolean(v.extract()?))
    } else if v.is_instance_of::<PyInt>() {
        Ok(toml::Value::Integer(v.extract()?))
    } else if v.is_instance_of::<PyFloat>() {
        Ok(toml::Value::Float(v.extract()?))
    } else if v.is_instance_of::<PyString>() {
        Ok(toml::Value::String(v.extract()?))
    } else if let Ok(list) = v.cast::<PyList>() {
        list.iter().map(|x| toml_value(key, &x)).collect::<PyResult<Vec<_>>>().map(toml::Value::Array)
    } else if let Ok(t) = v.cast::<PyTuple>() {
        t.iter().map(|x| toml_value(key, &x)).collect::<PyResult<Vec<_>>>().map(toml::Value::Array)
    } else if let Ok(d) = v.cast::<PyDict>() {
        let mut table = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String = k.extract()?;
            let x = toml_value(&format!("{key}.{k}"), &x)?;
            table.insert(k, x);
        }
        Ok(toml::Value::Table(table))
    } else {
        Err(PyValueError::new_err(format!(
            "{key}: a scenario value is a number, a string, a bool, or a list or dict of them, not {}",
            v.get_type().name()?
        )))
    }
}

/// The scenario (name, text, path, folder, builtin) with `overrides` set
/// (`rled::cli::embedded::scenario_with`).
#[pyfunction]
fn scenario_with(base: ScenarioTuple, overrides: &Bound<'_, PyDict>) -> PyResult<ScenarioTuple> {
    let (name, text, path, folder, builtin) = base;
    let base = ScenarioText { name, text, path, folder, builtin };
    let values = overrides
        .iter()
        .map(|(k, v)| {
            let k: String = k.extract()?;
            let v = toml_value(&k, &v)?;
            Ok((k, v))
        })
        .collect::<PyResult<Vec<_>>>()?;
    embedded::scenario_with(&base, &values).map(tuple).map_err(to_python)
}

/// `rled adapters` as JSON.
#[pyfunction]
fn adapters_json(py: Python<'_>) -> String {
    py.detach(embedded::adapters_json)
}

#[pymodule]
fn _rled(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(read_table, m)?)?;
    m.add_function(wrap_pyfunction!(write_table, m)?)?;
    m.add_function(wrap_pyfunction!(load_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_with, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_from_text, m)?)?;
    m.add_function(wrap_pyfunction!(adapters_json, m)?)?;
    m.add_class::<Stream>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
