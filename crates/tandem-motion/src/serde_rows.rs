//! Serde helpers: nalgebra matrices and vectors as plain nested lists (row-major), so that model
//! files are readable and match the reference data's conventions.

use nalgebra::{DMatrix, DVector, Quaternion, UnitQuaternion};
use serde::{Deserialize, Deserializer, Serialize, Serializer, de::Error};

fn to_rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    crate::gaussian::matrix_to_rows(m)
}

fn from_rows<E: Error>(rows: Vec<Vec<f64>>) -> Result<DMatrix<f64>, E> {
    let n = rows.len();
    let c = rows.first().map(|r| r.len()).unwrap_or(0);
    crate::gaussian::rows_to_matrix(&rows, n, c, "matrix").map_err(|e| E::custom(e.to_string()))
}

/// `DMatrix<f64>` as `[[row 0], [row 1], …]`.
pub mod matrix {
    use super::*;
    /// Serialises.
    pub fn serialize<S: Serializer>(m: &DMatrix<f64>, s: S) -> Result<S::Ok, S::Error> {
        to_rows(m).serialize(s)
    }
    /// Deserialises (rows must have equal lengths).
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<DMatrix<f64>, D::Error> {
        from_rows(Vec::<Vec<f64>>::deserialize(d)?)
    }
}

/// `DVector<f64>` as `[…]`.
pub mod vector {
    use super::*;
    /// Serialises.
    pub fn serialize<S: Serializer>(v: &DVector<f64>, s: S) -> Result<S::Ok, S::Error> {
        v.as_slice().serialize(s)
    }
    /// Deserialises.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<DVector<f64>, D::Error> {
        Ok(DVector::from_vec(Vec::<f64>::deserialize(d)?))
    }
}

/// `Vec<DVector<f64>>` as `[[…], …]`.
pub mod vectors {
    use super::*;
    /// Serialises.
    pub fn serialize<S: Serializer>(v: &[DVector<f64>], s: S) -> Result<S::Ok, S::Error> {
        let rows: Vec<&[f64]> = v.iter().map(|x| x.as_slice()).collect();
        rows.serialize(s)
    }
    /// Deserialises.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<DVector<f64>>, D::Error> {
        Ok(Vec::<Vec<f64>>::deserialize(d)?
            .into_iter()
            .map(DVector::from_vec)
            .collect())
    }
}

/// `Vec<DMatrix<f64>>` as `[[[…], …], …]`.
pub mod matrices {
    use super::*;
    /// Serialises.
    pub fn serialize<S: Serializer>(v: &[DMatrix<f64>], s: S) -> Result<S::Ok, S::Error> {
        let all: Vec<Vec<Vec<f64>>> = v.iter().map(to_rows).collect();
        all.serialize(s)
    }
    /// Deserialises.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<DMatrix<f64>>, D::Error> {
        Vec::<Vec<Vec<f64>>>::deserialize(d)?
            .into_iter()
            .map(from_rows)
            .collect()
    }
}

/// `Option<UnitQuaternion<f64>>` as `[w, x, y, z]` or `null`.
pub mod opt_quat {
    use super::*;
    /// Serialises.
    pub fn serialize<S: Serializer>(
        q: &Option<UnitQuaternion<f64>>,
        s: S,
    ) -> Result<S::Ok, S::Error> {
        q.map(|q| [q.w, q.i, q.j, q.k]).serialize(s)
    }
    /// Deserialises (normalises; rejects a zero or non-finite quaternion).
    pub fn deserialize<'de, D: Deserializer<'de>>(
        d: D,
    ) -> Result<Option<UnitQuaternion<f64>>, D::Error> {
        match Option::<[f64; 4]>::deserialize(d)? {
            None => Ok(None),
            Some(v) => {
                let n = Quaternion::new(v[0], v[1], v[2], v[3]).norm();
                if !(n.is_finite() && n > 1e-9) {
                    return Err(D::Error::custom("quaternion must be finite and non-zero"));
                }
                Ok(Some(UnitQuaternion::new_normalize(Quaternion::new(
                    v[0], v[1], v[2], v[3],
                ))))
            }
        }
    }
}
