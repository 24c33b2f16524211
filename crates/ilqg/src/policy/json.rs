//! The policy as JSON: rows, as the policy file has always been
//! (`x_nominal` K+1 rows of nx, `u_nominal` K rows of nu, `feedback_gains` K
//! matrices of nu rows × nx columns, unbounded limits `null`), read straight
//! into the flat knot-major buffers and written from them, with no nested
//! copy on the way.

use serde::de::{DeserializeSeed, SeqAccess, Visitor};
use serde::ser::SerializeStruct;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::{AffinePolicy, PolicyError};

impl Serialize for AffinePolicy {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("AffinePolicy", 5)?;
        st.serialize_field("x_nominal", &Rows(&self.x, self.nx))?;
        st.serialize_field("u_nominal", &Rows(&self.u, self.nu))?;
        st.serialize_field("feedback_gains", &Gains(self))?;
        st.serialize_field("u_min", &Nullable(&self.u_min))?;
        st.serialize_field("u_max", &Nullable(&self.u_max))?;
        st.end()
    }
}

/// Flat values written as rows of `width`.
struct Rows<'a>(&'a [f64], usize);

impl Serialize for Rows<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.0.chunks(self.1.max(1)))
    }
}

/// Every L_k as nu rows of nx (stored column-major).
struct Gains<'a>(&'a AffinePolicy);

impl Serialize for Gains<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let p = self.0;
        s.collect_seq((0..p.horizon).map(|k| GainRows(p.gain_flat(k), p.nu, p.nx)))
    }
}

struct GainRows<'a>(&'a [f64], usize, usize);

impl Serialize for GainRows<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let (g, nu, nx) = (self.0, self.1, self.2);
        s.collect_seq((0..nu).map(|i| GainRow(g, nu, nx, i)))
    }
}

struct GainRow<'a>(&'a [f64], usize, usize, usize);

impl Serialize for GainRow<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let (g, nu, nx, i) = (self.0, self.1, self.2, self.3);
        s.collect_seq((0..nx).map(|j| g[j * nu + i]))
    }
}

/// Limits with ±∞ written as `null`.
struct Nullable<'a>(&'a [f64]);

impl Serialize for Nullable<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.0.iter().map(|v| v.is_finite().then_some(*v)))
    }
}

/// A list of rows of numbers read into one flat buffer (`x_nominal`,
/// `u_nominal`): the width is the first row's; the first row of another
/// width is remembered, for [`AffinePolicy::from_nested`] to name.
#[derive(Debug, Default)]
pub struct NestedRows {
    data: Vec<f64>,
    width: usize,
    rows: usize,
    bad_row: Option<usize>,
}

/// A list of matrices (rows of numbers) read into one flat buffer, each
/// matrix column-major (`feedback_gains`): the shape is the first matrix's;
/// the first matrix of another shape is remembered.
#[derive(Debug, Default)]
pub struct NestedGains {
    data: Vec<f64>,
    rows: usize,
    cols: usize,
    knots: usize,
    bad_knot: Option<usize>,
}

/// Appends a list of numbers to a buffer; its value is how many.
struct Append<'a>(&'a mut Vec<f64>);

impl<'de> DeserializeSeed<'de> for Append<'_> {
    type Value = usize;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<usize, D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for Append<'_> {
    type Value = usize;
    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("a list of numbers")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<usize, A::Error> {
        let mut n = 0;
        while let Some(v) = seq.next_element::<f64>()? {
            self.0.push(v);
            n += 1;
        }
        Ok(n)
    }
}

impl<'de> Deserialize<'de> for NestedRows {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_seq(RowsVisitor)
    }
}

struct RowsVisitor;

impl<'de> Visitor<'de> for RowsVisitor {
    type Value = NestedRows;
    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("a list of rows of numbers")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<NestedRows, A::Error> {
        let mut out = NestedRows::default();
        while let Some(n) = seq.next_element_seed(Append(&mut out.data))? {
            if out.rows == 0 {
                out.width = n;
            } else if n != out.width && out.bad_row.is_none() {
                out.bad_row = Some(out.rows);
            }
            out.rows += 1;
        }
        Ok(out)
    }
}

impl<'de> Deserialize<'de> for NestedGains {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_seq(GainsVisitor)
    }
}

struct GainsVisitor;

impl<'de> Visitor<'de> for GainsVisitor {
    type Value = NestedGains;
    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("a list of matrices (lists of rows of numbers)")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<NestedGains, A::Error> {
        let mut out = NestedGains::default();
        let mut scratch = vec![];
        while let Some((rows, cols)) = seq.next_element_seed(Matrix(&mut scratch))? {
            if out.knots == 0 {
                (out.rows, out.cols) = (rows, cols);
            }
            if cols != usize::MAX && (rows, cols) == (out.rows, out.cols) {
                // Row-major as read → column-major.
                for j in 0..cols {
                    out.data.extend((0..rows).map(|i| scratch[i * cols + j]));
                }
            } else if out.bad_knot.is_none() {
                out.bad_knot = Some(out.knots);
            }
            out.knots += 1;
        }
        Ok(out)
    }
}

/// One matrix into `scratch` (row-major); its value is (rows, columns), with
/// columns `usize::MAX` when the rows differ in length.
struct Matrix<'a>(&'a mut Vec<f64>);

impl<'de> DeserializeSeed<'de> for Matrix<'_> {
    type Value = (usize, usize);
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(usize, usize), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for Matrix<'_> {
    type Value = (usize, usize);
    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("a matrix (a list of rows of numbers)")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(usize, usize), A::Error> {
        self.0.clear();
        let (mut rows, mut cols) = (0, 0);
        while let Some(n) = seq.next_element_seed(Append(self.0))? {
            if rows == 0 {
                cols = n;
            } else if n != cols {
                cols = usize::MAX;
            }
            rows += 1;
        }
        Ok((rows, cols))
    }
}

/// The five fields of the policy as JSON, read without a nested copy.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PolicyJson {
    x_nominal: NestedRows,
    u_nominal: NestedRows,
    feedback_gains: NestedGains,
    u_min: Vec<Option<f64>>,
    u_max: Vec<Option<f64>>,
}

impl<'de> Deserialize<'de> for AffinePolicy {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let j = PolicyJson::deserialize(d)?;
        AffinePolicy::from_nested(
            j.x_nominal,
            j.u_nominal,
            j.feedback_gains,
            &j.u_min,
            &j.u_max,
        )
        .map_err(serde::de::Error::custom)
    }
}

impl AffinePolicy {
    /// The policy read as rows ([`NestedRows`], [`NestedGains`]) and limits
    /// (`None` = none), checked as [`Self::validate`] checks: the buffers
    /// move in, nothing is copied.
    pub fn from_nested(
        x_nominal: NestedRows,
        u_nominal: NestedRows,
        feedback_gains: NestedGains,
        u_min: &[Option<f64>],
        u_max: &[Option<f64>],
    ) -> Result<Self, PolicyError> {
        let (nx, nu) = (x_nominal.width, u_nominal.width);
        let row = |field, knot, shape: String| PolicyError::Row { field, knot, shape };
        if let Some(k) = x_nominal.bad_row {
            return Err(row("x_nominal", k, nx.to_string()));
        }
        if let Some(k) = u_nominal.bad_row {
            return Err(row("u_nominal", k, nu.to_string()));
        }
        let g = &feedback_gains;
        let gain_knots = g.knots;
        if let Some(k) = g
            .bad_knot
            .or((g.knots > 0 && (g.rows, g.cols) != (nu, nx)).then_some(0))
        {
            return Err(row("feedback_gains", k, format!("{nu} rows of {nx}")));
        }
        let lower = u_min.iter().map(|v| v.unwrap_or(f64::NEG_INFINITY));
        let upper = u_max.iter().map(|v| v.unwrap_or(f64::INFINITY));
        let p = AffinePolicy {
            nx,
            nu,
            horizon: u_nominal.rows,
            x: x_nominal.data,
            u: u_nominal.data,
            gains: feedback_gains.data,
            u_min: lower.collect(),
            u_max: upper.collect(),
        };
        // Whole rows, so a count that differs is a count of knots.
        if p.x.len() != (p.horizon + 1) * nx && nx > 0 {
            return Err(PolicyError::Knots {
                field: "x_nominal",
                expected: p.horizon + 1,
                got: x_nominal.rows,
            });
        }
        if gain_knots != p.horizon && p.horizon > 0 {
            return Err(PolicyError::Knots {
                field: "feedback_gains",
                expected: p.horizon,
                got: gain_knots,
            });
        }
        p.validate()?;
        Ok(p)
    }
}
