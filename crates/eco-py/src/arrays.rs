//! Numbers in from Python: every array the bindings take goes through [`f64_vec`], which reads
//! it correctly whatever its strides, byte order or dtype, or refuses it with a reason.
//!
//! An array that already is native float64, contiguous and aligned is copied as it is; for
//! anything else numpy itself makes the copy the core reads (`ascontiguousarray(x,
//! dtype=float64)`). Borrowing a strided or misaligned view in place (e.g. a column of a
//! structured array, whose stride is not a multiple of 8 bytes) is what went wrong before, so
//! no other view of the caller's memory is read.

use numpy::{PyArrayMethods, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;

const NOT_NUMBERS: &str = "must be a 1-D array of numbers";

/// The values of a 1-D array or sequence of real numbers (ints or floats, any byte order or
/// layout) as f64. `Err` gives the reason it is refused (not 1-D, not real numbers).
pub fn f64_vec(x: &Bound<'_, PyAny>) -> PyResult<Result<Vec<f64>, String>> {
    // The common case, a native, aligned, contiguous float64 array (every array ecotraj itself
    // hands out), is copied directly: a host loop passes several per step.
    if let Ok(a) = x.extract::<PyReadonlyArray1<'_, f64>>() {
        let aligned = (a.data() as usize) % std::mem::align_of::<f64>() == 0;
        if aligned {
            if let Ok(s) = a.as_slice() {
                return Ok(Ok(s.to_vec()));
            }
        }
    }
    // A list of Python floats (as JSON gives them) is read without numpy.
    if let Ok(l) = x.cast::<pyo3::types::PyList>() {
        let floats: Option<Vec<f64>> =
            l.iter().map(|y| y.cast::<pyo3::types::PyFloat>().ok().map(|f| f.value())).collect();
        if let Some(values) = floats {
            return Ok(Ok(values));
        }
    }
    let np = x.py().import("numpy")?;
    let arr = match np.call_method1("asarray", (x,)) {
        Ok(a) => a,
        Err(_) => return Ok(Err(NOT_NUMBERS.into())),
    };
    let ndim: usize = arr.getattr("ndim")?.extract()?;
    if ndim != 1 {
        let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
        return Ok(Err(format!("{NOT_NUMBERS}, got shape {shape:?}")));
    }
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "f" | "i" | "u") {
        let dtype = arr.getattr("dtype")?.str()?.to_string();
        return Ok(Err(format!("{NOT_NUMBERS}, got dtype {dtype}")));
    }
    let kw = pyo3::types::PyDict::new(x.py());
    kw.set_item("dtype", np.getattr("float64")?)?;
    let contiguous = np.call_method("ascontiguousarray", (arr,), Some(&kw))?;
    let a: PyReadonlyArray1<'_, f64> = contiguous.extract()?;
    debug_assert!(a.is_c_contiguous());
    Ok(Ok(a.as_slice().expect("ascontiguousarray is contiguous").to_vec()))
}
