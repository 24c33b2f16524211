//! `ofc.Policy`: a feedback law u = clamp(ū + L(x − x̄)) read from, or
//! written to, an `ofc-policy/2` file; and the three converters of the law
//! to NumPy arrays that `Policy` and `Result` share.

use std::path::PathBuf;

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;

use crate::{err, vector_of};

/// x̄ as a (K+1) × nx array.
pub(crate) fn x_array<'py>(py: Python<'py>, p: &ilqg::AffinePolicy) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_vec((p.horizon() + 1, p.nx()), p.x_nominal().to_vec())
        .expect("the policy's own shape")
        .into_pyarray(py)
}

/// ū as a K × nu array.
pub(crate) fn u_array<'py>(py: Python<'py>, p: &ilqg::AffinePolicy) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_vec((p.horizon(), p.nu()), p.u_nominal().to_vec())
        .expect("the policy's own shape")
        .into_pyarray(py)
}

/// L as a K × nu × nx array (entry [k, i, j] = L_k(i, j)).
pub(crate) fn gains_array<'py>(
    py: Python<'py>,
    p: &ilqg::AffinePolicy,
) -> Bound<'py, PyArray3<f64>> {
    Array3::from_shape_fn((p.horizon(), p.nu(), p.nx()), |(k, i, j)| p.gain(k)[(i, j)])
        .into_pyarray(py)
}

/// A feedback policy in the `ofc-policy/2` format: x̄, ū, L, the torque
/// limits, and the planning model (self-contained).
#[pyclass(name = "Policy", module = "ofc", frozen)]
pub(crate) struct PyPolicy {
    /// The file: its metadata and the law itself.
    pub(crate) pf: ofc_policy::PolicyFile,
}

impl PyPolicy {
    pub(crate) fn new(pf: ofc_policy::PolicyFile) -> Self {
        Self { pf }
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
        self.pf
            .write(&path, force)
            .map_err(|e| err(e.to_string().replace("--force", "force=True")))
    }

    /// The policy as JSON text, byte for byte what `write` writes.
    fn to_json(&self) -> String {
        self.pf.to_json()
    }

    /// Control period (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.pf.meta.dt
    }

    /// Control steps K.
    #[getter]
    fn steps(&self) -> usize {
        self.pf.horizon()
    }

    /// Joint names, in state order.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.pf.meta.joint_names.clone()
    }

    /// The target position (m).
    #[getter]
    fn target<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.pf.meta.target_position.to_vec()).into_pyarray(py)
    }

    /// x̄: (K+1) × 2n.
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        x_array(py, &self.pf.policy)
    }

    /// ū: K × n.
    #[getter]
    fn u<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        u_array(py, &self.pf.policy)
    }

    /// L: K × n × 2n.
    #[getter]
    fn gains<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f64>> {
        gains_array(py, &self.pf.policy)
    }

    /// u = clamp(ū_k + L_k (x − x̄_k)) at control step k (0 ≤ k < K).
    fn control<'py>(
        &self,
        py: Python<'py>,
        k: usize,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.pf.meta.joint_names.len();
        if k >= self.pf.horizon() {
            return Err(err(format!(
                "control: k = {k} must be below K = {}",
                self.pf.horizon()
            )));
        }
        let x = vector_of(x, "control: x (2n entries: q, then q̇)", 2 * n)?;
        let mut u = vec![0.0; n];
        self.pf.policy.control(k, &x, &mut u);
        Ok(Array1::from(u).into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        format!(
            "Policy(format={:?}, joints={}, steps={}, dt={})",
            self.pf.meta.format,
            self.pf.meta.joint_names.len(),
            self.pf.horizon(),
            self.pf.meta.dt
        )
    }
}
