//! Reading a policy file: the law's five keys straight into the law's flat
//! buffers ([`ilqg::NestedRows`], [`ilqg::NestedGains`]), every other key
//! into [`PolicyMeta`], which refuses the keys it does not know.

use serde::de::{Error, MapAccess, Visitor};
use serde::{Deserialize, Deserializer};

use crate::{AffinePolicy, PolicyFile, PolicyMeta};

/// A policy file as read, its law not yet checked.
pub(crate) struct FileJson {
    meta: PolicyMeta,
    x_nominal: ilqg::NestedRows,
    u_nominal: ilqg::NestedRows,
    feedback_gains: ilqg::NestedGains,
    u_min: Vec<Option<f64>>,
    u_max: Vec<Option<f64>>,
}

impl FileJson {
    /// The file, its law checked (shapes, finite numbers, limits).
    pub(crate) fn into_file(self) -> Result<PolicyFile, ilqg::PolicyError> {
        let policy = AffinePolicy::from_nested(
            self.x_nominal,
            self.u_nominal,
            self.feedback_gains,
            &self.u_min,
            &self.u_max,
        )?;
        Ok(PolicyFile {
            meta: self.meta,
            policy,
        })
    }
}

impl<'de> Deserialize<'de> for FileJson {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_map(FileVisitor)
    }
}

struct FileVisitor;

impl<'de> Visitor<'de> for FileVisitor {
    type Value = FileJson;
    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("an ofc policy file (a JSON object)")
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<FileJson, A::Error> {
        let mut meta = serde_json::Map::new();
        let (mut x, mut u, mut gains, mut lo, mut hi) = (None, None, None, None, None);
        fn once<T, E: Error>(slot: &mut Option<T>, v: T, key: &'static str) -> Result<(), E> {
            if slot.replace(v).is_some() {
                return Err(E::duplicate_field(key));
            }
            Ok(())
        }
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                "x_nominal" => once(&mut x, map.next_value()?, "x_nominal")?,
                "u_nominal" => once(&mut u, map.next_value()?, "u_nominal")?,
                "feedback_gains" => once(&mut gains, map.next_value()?, "feedback_gains")?,
                "u_min" => once(&mut lo, map.next_value()?, "u_min")?,
                "u_max" => once(&mut hi, map.next_value()?, "u_max")?,
                _ => {
                    let v: serde_json::Value = map.next_value()?;
                    if meta.insert(key.clone(), v).is_some() {
                        return Err(A::Error::custom(format!("duplicate field `{key}`")));
                    }
                }
            }
        }
        let meta = PolicyMeta::deserialize(serde_json::Value::Object(meta))
            .map_err(|e| A::Error::custom(e.to_string()))?;
        Ok(FileJson {
            meta,
            x_nominal: x.ok_or_else(|| A::Error::missing_field("x_nominal"))?,
            u_nominal: u.ok_or_else(|| A::Error::missing_field("u_nominal"))?,
            feedback_gains: gains.ok_or_else(|| A::Error::missing_field("feedback_gains"))?,
            u_min: lo.ok_or_else(|| A::Error::missing_field("u_min"))?,
            u_max: hi.ok_or_else(|| A::Error::missing_field("u_max"))?,
        })
    }
}
