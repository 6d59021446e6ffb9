//! Python objects <-> TOML: the conversion between Python dicts and TOML tables that scenarios
//! and wreck files built from Python go through. Hand-written because no crate converts PyO3
//! objects to `toml::Value` (`pythonize` targets serde data models and would add a second
//! conversion layer).

use std::path::Path;

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

use crate::MudpenError;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

fn type_err_at(path: &str, what: &str) -> PyErr {
    let at = if path.is_empty() { "<top>" } else { path };
    PyTypeError::new_err(format!("{at}: {what}"))
}

fn join_key(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_owned()
    } else {
        format!("{path}.{key}")
    }
}

/// Converts a Python value (dict, list/tuple, str, bool, int, float, and anything with
/// `__index__` or `__float__` such as numpy scalars) to TOML. `path` names the key for errors.
fn py_to_toml(obj: &Bound<'_, PyAny>, path: &str) -> PyResult<toml::Value> {
    if let Ok(d) = obj.downcast::<PyDict>() {
        return Ok(toml::Value::Table(dict_to_table(d, path)?));
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(obj.extract()?));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() || obj.hasattr("__index__")? {
        let v: i64 = obj
            .call_method0("__index__")?
            .extract()
            .map_err(|_| type_err_at(path, "integer out of the 64-bit range"))?;
        return Ok(toml::Value::Integer(v));
    }
    if obj.is_instance_of::<PyFloat>() || obj.hasattr("__float__")? {
        let v: f64 = obj.call_method0("__float__")?.extract()?;
        return Ok(toml::Value::Float(v));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for (i, item) in obj.try_iter()?.enumerate() {
            items.push(py_to_toml(&item?, &format!("{path}[{i}]"))?);
        }
        return Ok(toml::Value::Array(items));
    }
    if obj.is_none() {
        return Err(type_err_at(
            path,
            "None has no TOML spelling: leave the key out to take its default",
        ));
    }
    if obj.hasattr("tolist")? {
        // numpy arrays
        return py_to_toml(&obj.call_method0("tolist")?, path);
    }
    let ty = obj.get_type().name()?.to_string();
    Err(type_err_at(
        path,
        &format!("a {ty} has no TOML spelling (expected dict, list, str, bool, int or float)"),
    ))
}

fn dict_to_table(d: &Bound<'_, PyDict>, path: &str) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    for (k, v) in d.iter() {
        let key: String = k
            .extract()
            .map_err(|_| type_err_at(path, "table keys must be strings"))?;
        let value = py_to_toml(&v, &join_key(path, &key))?;
        t.insert(key, value);
    }
    Ok(t)
}

fn toml_to_py<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => s.into_pyobject(py)?.into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any(),
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any(),
        toml::Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(toml_to_py(py, item)?)?;
            }
            list.into_any()
        }
        toml::Value::Table(t) => table_to_py(py, t)?.into_any(),
    })
}

pub(crate) fn table_to_py<'py>(py: Python<'py>, t: &toml::Table) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in t {
        d.set_item(k, toml_to_py(py, v)?)?;
    }
    Ok(d)
}

/// TOML text of a dict, or a [`TomlSyntaxError`]-free error naming the key.
pub(crate) fn dict_to_toml_text(d: &Bound<'_, PyDict>) -> PyResult<String> {
    let t = dict_to_table(d, "")?;
    toml::to_string(&t).map_err(|e| PyValueError::new_err(format!("cannot write as TOML: {e}")))
}

/// The file's text with a relative `constants.file` made absolute against `base_dir`, so the
/// text can be written anywhere (a temporary directory) and still find its include.
pub(crate) fn relocatable_text(text: &str, base_dir: Option<&Path>) -> PyResult<String> {
    let Some(base) = base_dir else {
        return Ok(text.to_owned());
    };
    let mut t: toml::Table = toml::from_str(text)
        .map_err(|e| MudpenError::new_err(format!("internal error: re-reading TOML: {e}")))?;
    let file = t
        .get_mut("constants")
        .and_then(toml::Value::as_table_mut)
        .and_then(|c| c.get_mut("file"));
    match file {
        Some(toml::Value::String(f)) if Path::new(f.as_str()).is_relative() => {
            let abs = std::path::absolute(base.join(f.as_str()))?;
            *f = abs.to_string_lossy().into_owned();
            toml::to_string(&t)
                .map_err(|e| MudpenError::new_err(format!("internal error: writing TOML: {e}")))
        }
        _ => Ok(text.to_owned()),
    }
}
