//! `ofc.Policy`: a feedback law u = clamp(ū + L(x − x̄)) read from, or
//! written to, an `ofc-policy/2` file; and the two converters from nested
//! rows to NumPy arrays that `Policy` and `Result` share.

use std::path::PathBuf;

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;

use crate::{err, vector_of};

pub(crate) fn rows_to_array2<'py>(
    py: Python<'py>,
    rows: &[Vec<f64>],
    cols: usize,
) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    Array2::from_shape_vec((rows.len(), cols), flat)
        .expect("rows of equal length")
        .into_pyarray(py)
}

pub(crate) fn gains_to_array3<'py>(
    py: Python<'py>,
    gains: &[Vec<Vec<f64>>],
) -> Bound<'py, PyArray3<f64>> {
    let (n, nx) = gains
        .first()
        .map(|g| (g.len(), g.first().map_or(0, Vec::len)))
        .unwrap_or((0, 0));
    let flat: Vec<f64> = gains.iter().flatten().flatten().copied().collect();
    Array3::from_shape_vec((gains.len(), n, nx), flat)
        .expect("gains of equal shape")
        .into_pyarray(py)
}

/// A feedback policy in the `ofc-policy/2` format: x̄, ū, L, the torque
/// limits, and the planning model (self-contained).
#[pyclass(name = "Policy", module = "ofc", frozen)]
pub(crate) struct PyPolicy {
    pub(crate) pf: ofc_policy::PolicyFile,
    /// The feedback law of `pf`, built once (not per `control` call).
    pub(crate) affine: ilqg::AffinePolicy,
}

impl PyPolicy {
    pub(crate) fn new(pf: ofc_policy::PolicyFile) -> Self {
        let affine = pf.to_affine();
        Self { pf, affine }
    }
}

#[pymethods]
impl PyPolicy {
    /// Reads and validates a policy file (`ofc-policy/2`, or `/1`).
    #[staticmethod]
    fn read(path: PathBuf) -> PyResult<Self> {
        let pf = ofc_policy::PolicyFile::read(&path).map_err(err)?;
        Ok(Self::new(pf))
    }

    /// Parses a policy from JSON text.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        let pf = ofc_policy::PolicyFile::from_json_str(text, "<string>").map_err(err)?;
        Ok(Self::new(pf))
    }

    /// Writes the policy as JSON. An existing file is kept (an `ofc.Error`)
    /// unless `force=True`, as `ofc solve -o` does.
    #[pyo3(signature = (path, force = false))]
    fn write(&self, path: PathBuf, force: bool) -> PyResult<()> {
        experiments::write_new(&path, &self.pf.to_json(), force)
            .map_err(|e| err(e.to_string().replace("--force", "force=True")))
    }

    /// The policy as JSON text, byte for byte what `write` writes.
    fn to_json(&self) -> String {
        self.pf.to_json()
    }

    /// Control period (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.pf.dt
    }

    /// Control steps K.
    #[getter]
    fn steps(&self) -> usize {
        self.pf.horizon()
    }

    /// Joint names, in state order.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.pf.joint_names.clone()
    }

    /// The target position (m).
    #[getter]
    fn target<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.pf.target_position.to_vec()).into_pyarray(py)
    }

    /// x̄: (K+1) × 2n.
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows_to_array2(py, &self.pf.x_nominal, self.pf.x_nominal[0].len())
    }

    /// ū: K × n.
    #[getter]
    fn u<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows_to_array2(py, &self.pf.u_nominal, self.pf.joint_names.len())
    }

    /// L: K × n × 2n.
    #[getter]
    fn gains<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f64>> {
        gains_to_array3(py, &self.pf.feedback_gains)
    }

    /// u = clamp(ū_k + L_k (x − x̄_k)) at control step k (0 ≤ k < K).
    fn control<'py>(
        &self,
        py: Python<'py>,
        k: usize,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.pf.joint_names.len();
        if k >= self.pf.horizon() {
            return Err(err(format!(
                "control: k = {k} must be below K = {}",
                self.pf.horizon()
            )));
        }
        let x = vector_of(x, "control: x (2n entries: q, then q̇)", 2 * n)?;
        let mut u = vec![0.0; n];
        self.affine.control(k, &x, &mut u);
        Ok(Array1::from(u).into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        format!(
            "Policy(format={:?}, joints={}, steps={}, dt={})",
            self.pf.format,
            self.pf.joint_names.len(),
            self.pf.horizon(),
            self.pf.dt
        )
    }
}
