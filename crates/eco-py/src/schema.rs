//! eco-core's values across the boundary whole, as their serde form (pythonize): a vehicle,
//! the controller settings, a horizon problem and a plan are each defined once, by their
//! eco-core struct, and cross as its serde data rather than field by field.
//!
//! The dicts of the Python API are flat: a vehicle's keys, the settings' and the planner
//! protocol's problem carry the fields of the nested blocks (`LIFTED`: the problem's
//! `weights`, `band` and `vehicle`, a vehicle's `fuel`, ...) at the top level. [`to_flat`] and
//! [`from_flat`] are that one rule, both ways; the field names are the structs' own, but
//! for the fuel model's `o`, `c` (`fuel_o`, `fuel_c`) and the emergency settings'
//! (`emergency_jerk_max`, `emergency_release_steps`), which would be ambiguous.

use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde::{de::DeserializeOwned, Serialize};

use crate::errors::{invalid, InternalError};
use crate::objects::{number, text};

/// The nested blocks whose fields the flat dicts carry at the top level.
const LIFTED: &[&str] = &["weights", "band", "vehicle", "fuel", "terminal", "emergency"];

/// The flat dicts' key of `field` of the nested block `block` ("" at the top level).
fn flat_name(block: &str, field: &str) -> String {
    match (block, field) {
        ("fuel", "o" | "c") | ("emergency", _) => format!("{block}_{field}"),
        _ => field.to_string(),
    }
}

/// Any eco-core value as Python data: its serde form (dicts, lists, floats; NaN stays NaN).
pub fn to_py<'py, T: Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    let x = pythonize::pythonize(py, value).map_err(|e| PyErr::new::<InternalError, _>(e.to_string()))?;
    as_lists(x)
}

/// `x` with its tuples (pythonize's form of a fixed-size array, the fuel coefficients) as
/// lists, as JSON has them.
fn as_lists(x: Bound<'_, PyAny>) -> PyResult<Bound<'_, PyAny>> {
    if let Ok(t) = x.cast::<PyTuple>() {
        return Ok(PyList::new(x.py(), t.iter().map(as_lists).collect::<PyResult<Vec<_>>>()?)?.into_any());
    }
    if let Ok(d) = x.cast::<PyDict>() {
        for (k, y) in d.iter().collect::<Vec<_>>() {
            if y.is_instance_of::<PyTuple>() || y.is_instance_of::<PyDict>() {
                d.set_item(k, as_lists(y)?)?;
            }
        }
    }
    Ok(x)
}

/// The serde form of a value of some type with every optional field present: the shape of
/// that type's flat dict (its keys, and the kind of each value). Made once per interpreter
/// (a conversion is on the path of every planner call).
pub struct Template {
    cell: PyOnceLock<Py<PyDict>>,
    make: fn(Python<'_>) -> PyResult<Bound<'_, PyAny>>,
    named: &'static [NamedField],
}

/// A flat key that may also be set by name (a string), and the parse of the name into the
/// key's serde form; the serde form may be None (`terminal_cost="none"`), a value like any
/// other where the name gives it.
pub struct NamedField {
    /// The flat key.
    pub key: &'static str,
    /// The name's serde form, or the error naming what is wrong with it.
    pub parse: for<'py> fn(Python<'py>, &str) -> PyResult<Bound<'py, PyAny>>,
}

impl Template {
    /// The template `make` gives (the serde form of a value, see [`to_py`]).
    pub const fn new(make: fn(Python<'_>) -> PyResult<Bound<'_, PyAny>>) -> Self {
        Template { cell: PyOnceLock::new(), make, named: &[] }
    }

    /// As [`Template::new`], with the keys `named` also set by name in [`overlay`].
    pub const fn with_named(make: fn(Python<'_>) -> PyResult<Bound<'_, PyAny>>, named: &'static [NamedField]) -> Self {
        Template { cell: PyOnceLock::new(), make, named }
    }

    /// The serde form of `x` given for `key` by name, if `key` takes a name and `x` is a string.
    fn parse_named<'py>(&self, key: &Bound<'py, PyAny>, x: &Bound<'py, PyAny>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let Some(field) = self.named.iter().find(|f| key.eq(f.key).unwrap_or(false)) else { return Ok(None) };
        if !x.is_instance_of::<PyString>() {
            return Ok(None);
        }
        (field.parse)(x.py(), &x.extract::<String>()?).map(Some)
    }

    fn get<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = self.cell.get_or_try_init(py, || Ok::<_, PyErr>((self.make)(py)?.cast_into::<PyDict>()?.unbind()))?;
        Ok(d.bind(py).clone())
    }

    /// The keys of the flat dict, as a dict of their template values.
    pub fn keys<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (out, t) = (PyDict::new(py), self.get(py)?);
        lift(&out, "", Some(&t), &t)?;
        Ok(out)
    }
}

fn as_dict<'py>(x: &Bound<'py, PyAny>) -> Option<Bound<'py, PyDict>> {
    x.cast::<PyDict>().ok().cloned()
}

/// `value` as the flat dict of the Python API. The keys are those of `template`, a value of
/// the same type with every optional field present: a field that is None in `value` (and each
/// field of a block that is, as `terminal` without a terminal condition) is None.
pub fn to_flat<'py, T: Serialize>(py: Python<'py>, value: &T, template: &Template) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let v = to_py(py, value)?;
    lift(&out, "", as_dict(&v).as_ref(), &template.get(py)?)?;
    Ok(out)
}

/// A value whose per-stage arrays cross as numpy arrays. They are moved out before the rest
/// crosses as serde data, so that no stage value becomes a Python float on the way: a host
/// loop converts a problem and a plan every step.
pub trait StageArrays: Clone {
    /// The arrays' keys, top-level fields of the flat dict.
    const KEYS: &'static [&'static str];
    /// The arrays, in the order of `KEYS`.
    fn arrays_mut(&mut self) -> Vec<&mut Vec<f64>>;
}

/// [`to_flat`] for a value with stage arrays, the arrays as numpy arrays.
pub fn to_flat_arrays<'py, T: Serialize + StageArrays>(
    py: Python<'py>,
    value: &T,
    template: &Template,
) -> PyResult<Bound<'py, PyDict>> {
    let mut bare = value.clone();
    let arrays: Vec<Vec<f64>> = bare.arrays_mut().into_iter().map(std::mem::take).collect();
    let out = to_flat(py, &bare, template)?;
    for (key, a) in T::KEYS.iter().zip(arrays) {
        out.set_item(key, numpy::PyArray1::from_vec(py, a))?;
    }
    Ok(out)
}

/// [`from_flat`] for a value with stage arrays: each read straight from its array or
/// sequence (`arrays::f64_vec`), an error naming its key if it is not one of numbers.
pub fn from_flat_arrays<T: DeserializeOwned + StageArrays>(
    prefix: &str,
    flat: &Bound<'_, PyDict>,
    template: &Template,
) -> PyResult<T> {
    let (py, rest) = (flat.py(), flat.copy()?);
    let mut arrays = Vec::with_capacity(T::KEYS.len());
    for key in T::KEYS {
        let values = match flat.get_item(key)?.filter(|x| !x.is_none()) {
            Some(x) => {
                rest.set_item(key, PyList::empty(py))?;
                crate::arrays::f64_vec(&x)?.map_err(|reason| invalid(&format!("{prefix}{key}"), reason))?
            }
            None => Vec::new(),
        };
        arrays.push(values);
    }
    let mut value: T = from_flat(prefix, &rest, template)?;
    for (slot, a) in value.arrays_mut().into_iter().zip(arrays) {
        *slot = a;
    }
    Ok(value)
}

fn lift(out: &Bound<'_, PyDict>, block: &str, v: Option<&Bound<'_, PyDict>>, t: &Bound<'_, PyDict>) -> PyResult<()> {
    for k in t.keys() {
        let key: String = k.extract()?;
        let x = match v {
            Some(v) => v.get_item(&key)?.unwrap_or_else(|| out.py().None().into_bound(out.py())),
            None => out.py().None().into_bound(out.py()),
        };
        if LIFTED.contains(&key.as_str()) {
            let inner_t = t.get_item(&key)?.and_then(|t| as_dict(&t)).or_else(|| as_dict(&x));
            let inner_t = inner_t.unwrap_or_else(|| PyDict::new(out.py()));
            lift(out, &key, as_dict(&x).as_ref(), &inner_t)?;
        } else {
            out.set_item(flat_name(block, &key), x)?;
        }
    }
    Ok(())
}

/// The value of type `T` that the flat dict `flat` describes: each key of `template`'s flat
/// form found in `flat` and not None, checked against the template's type (a number, an array
/// of numbers, a string, a bool) so that an error names the key as `{prefix}{key}`; absent
/// keys take the struct's serde default, or are an error naming them. Keys `template` does
/// not have are ignored (`unknown_key` finds them).
pub fn from_flat<T: DeserializeOwned>(prefix: &str, flat: &Bound<'_, PyDict>, template: &Template) -> PyResult<T> {
    let py = flat.py();
    let nested = nest(prefix, "", flat, &template.get(py)?)?.unwrap_or_else(|| PyDict::new(py));
    // Deserialised again with the path tracked only to name what a refused value is.
    if let Ok(value) = pythonize::depythonize(nested.as_any()) {
        return Ok(value);
    }
    serde_path_to_error::deserialize(&mut pythonize::Depythonizer::from_object(nested.as_any())).map_err(|e| {
        let msg = e.inner().to_string();
        let (block, mut name) = flat_path(e.path());
        if let (true, Some(field)) = (name.is_empty(), msg.strip_prefix("missing field `")) {
            name = flat_name(&block, field.trim_end_matches('`'));
        }
        invalid(format!("{prefix}{name}").trim_end_matches('.'), msg)
    })
}

/// Where serde stopped, as the flat dicts name it: the innermost lifted block and the key
/// below it ("" where it stopped at the block itself).
fn flat_path(path: &serde_path_to_error::Path) -> (String, String) {
    let (mut block, mut name) = (String::new(), Vec::new());
    for segment in path.iter() {
        match segment {
            serde_path_to_error::Segment::Map { key } if name.is_empty() && LIFTED.contains(&key.as_str()) => {
                block = key.clone()
            }
            serde_path_to_error::Segment::Map { key } if name.is_empty() => name.push(flat_name(&block, key)),
            serde_path_to_error::Segment::Map { key } => name.push(key.clone()),
            serde_path_to_error::Segment::Seq { index } => name.push(index.to_string()),
            _ => {}
        }
    }
    (block, name.join("."))
}

/// The first key of `flat` that the flat form of `template` does not have, and the keys it
/// has (for the error that names them).
pub fn unknown_key(flat: &Bound<'_, PyDict>, template: &Template) -> PyResult<Option<(String, String)>> {
    let known = template.keys(flat.py())?;
    for k in flat.keys() {
        if !known.contains(&k)? {
            return Ok(Some((k.extract()?, known.keys().iter().map(|k| k.to_string()).collect::<Vec<_>>().join(", "))));
        }
    }
    Ok(None)
}

/// The nested form of `flat` along `t` (a level of the template), None for a block none of
/// whose fields is given.
fn nest<'py>(
    prefix: &str,
    block: &str,
    flat: &Bound<'py, PyDict>,
    t: &Bound<'py, PyDict>,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    let py = flat.py();
    let out = PyDict::new(py);
    for (k, tx) in t.iter() {
        let key: String = k.extract()?;
        if LIFTED.contains(&key.as_str()) {
            if let Some(inner) = nest(prefix, &key, flat, &as_dict(&tx).unwrap_or_else(|| PyDict::new(py)))? {
                out.set_item(&key, inner)?;
            }
            continue;
        }
        let name = flat_name(block, &key);
        match flat.get_item(&name)? {
            Some(x) if !x.is_none() => out.set_item(&key, checked(&|| format!("{prefix}{name}"), &x, &tx)?)?,
            _ => {}
        }
    }
    Ok((block.is_empty() || !out.is_empty()).then_some(out))
}

/// `x` checked against the type of the template's value `like`: a number (not a bool), a
/// whole number, an array of numbers (numpy arrays too), a string or a bool; anything else
/// (a nested value such as a forecast) is left to serde. `name` names it in an error (made
/// only then: a conversion is on the path of every planner call).
fn checked<'py>(
    name: &dyn Fn() -> String,
    x: &Bound<'py, PyAny>,
    like: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let py = x.py();
    if like.is_instance_of::<PyBool>() {
        if !x.is_instance_of::<PyBool>() {
            return Err(invalid(&name(), format!("must be True or False, got {}", x.repr()?)));
        }
    } else if like.is_instance_of::<PyInt>() {
        if x.is_instance_of::<PyBool>() || x.extract::<u64>().is_err() {
            return Err(invalid(&name(), format!("must be a whole number >= 0, got {}", x.repr()?)));
        }
    } else if like.is_instance_of::<PyFloat>() {
        if x.is_exact_instance_of::<PyFloat>() {
            return Ok(x.clone());
        }
        return Ok(PyFloat::new(py, number(&name(), x)?).into_any());
    } else if like.is_instance_of::<PyString>() {
        if x.is_exact_instance_of::<PyString>() {
            return Ok(x.clone());
        }
        return Ok(PyString::new(py, &text(&name(), x)?).into_any());
    } else if like.cast::<PyList>().is_ok_and(|l| l.iter().all(|y| y.is_instance_of::<PyFloat>())) {
        let values = crate::arrays::f64_vec(x)?.map_err(|reason| invalid(&name(), reason))?;
        return Ok(PyList::new(py, values)?.into_any());
    }
    Ok(x.clone())
}

/// The flat dict `base` (of `template`'s type) with `update`'s entries laid over it, but for
/// None (not given); a dict laid over a dict changes only the entries it gives (a partial
/// `electric` block over a preset's, where None is a value: `{"loss": None}`). A key that
/// `template` lets be set by name takes the whole value the name gives, None included
/// (`terminal_cost="none"` replaces the preset's cost).
pub fn overlay<'py>(
    base: &Bound<'py, PyDict>,
    update: &Bound<'py, PyDict>,
    template: &Template,
) -> PyResult<Bound<'py, PyDict>> {
    let out = base.copy()?;
    for (k, x) in update.iter() {
        if let Some(named) = template.parse_named(&k, &x)? {
            out.set_item(&k, named)?;
        } else if !x.is_none() {
            out.set_item(&k, merged(out.get_item(&k)?, x)?)?;
        }
    }
    Ok(out)
}

fn merged<'py>(base: Option<Bound<'py, PyAny>>, x: Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let (Some(b), Some(u)) = (base.and_then(|b| as_dict(&b)), as_dict(&x)) else { return Ok(x) };
    let out = b.copy()?;
    for (k, y) in u.iter() {
        out.set_item(&k, merged(out.get_item(&k)?, y)?)?;
    }
    Ok(out.into_any())
}
