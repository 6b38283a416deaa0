//! serde for `f64` values that may be NaN or infinite (a refused run has no overshoot, an
//! unstable one an infinite energy error): JSON has no such numbers and `serde_json` writes them
//! as `null`, which cannot tell NaN from infinity. Finite values are written as numbers,
//! non-finite ones as the strings `"NaN"`, `"inf"` and `"-inf"`; `null` reads back as NaN (the
//! files written before this module).

use serde::de::{self, Deserializer, Visitor};
use serde::{Deserialize, Serialize, Serializer};

/// The JSON form of one `f64`.
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum Repr {
    Number(f64),
    Text(String),
    Null(()),
}

fn to_repr(x: f64) -> Repr {
    if x.is_finite() {
        Repr::Number(x)
    } else if x.is_nan() {
        Repr::Text("NaN".into())
    } else if x > 0.0 {
        Repr::Text("inf".into())
    } else {
        Repr::Text("-inf".into())
    }
}

fn from_repr<E: de::Error>(r: Repr) -> Result<f64, E> {
    match r {
        Repr::Number(x) => Ok(x),
        Repr::Null(()) => Ok(f64::NAN),
        Repr::Text(t) => match t.as_str() {
            "NaN" => Ok(f64::NAN),
            "inf" => Ok(f64::INFINITY),
            "-inf" => Ok(f64::NEG_INFINITY),
            _ => Err(E::invalid_value(
                de::Unexpected::Str(&t),
                &"a number, null, \"NaN\", \"inf\" or \"-inf\"",
            )),
        },
    }
}

/// `#[serde(with = "float")]` on an `f64` field.
pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
    to_repr(*x).serialize(s)
}

/// `#[serde(with = "float")]` on an `f64` field.
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    from_repr(Repr::deserialize(d)?)
}

/// `#[serde(with = "float::option")]` on an `Option<f64>` field (`None` is `null`).
pub mod option {
    use super::*;

    /// Serialize `None` as `null`, `Some(x)` as [`super::serialize`] does.
    pub fn serialize<S: Serializer>(x: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        x.map(to_repr).serialize(s)
    }

    /// `null` is `None`.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        Option::<Repr>::deserialize(d)?.map(from_repr).transpose()
    }
}

/// `#[serde(with = "float::pairs")]` on a `Vec<(f64, f64)>` field.
pub mod pairs {
    use super::*;

    /// Each pair as a two-element array.
    pub fn serialize<S: Serializer>(v: &[(f64, f64)], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(|&(a, b)| (to_repr(a), to_repr(b))))
    }

    /// The inverse of [`serialize`].
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<(f64, f64)>, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Vec<(f64, f64)>;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a list of [x, y] pairs")
            }
            fn visit_seq<A: de::SeqAccess<'de>>(self, mut a: A) -> Result<Self::Value, A::Error> {
                let mut out = Vec::new();
                while let Some((x, y)) = a.next_element::<(Repr, Repr)>()? {
                    out.push((from_repr(x)?, from_repr(y)?));
                }
                Ok(out)
            }
        }
        d.deserialize_seq(V)
    }
}
