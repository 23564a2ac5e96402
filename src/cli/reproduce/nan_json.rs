//! Reading back the JSON that aero writes. JSON has no NaN, so serde_json writes a NaN
//! (an undefined standard error, the training improvement of a transferred policy) as
//! `null`; a report read back through [`from_str`] gets NaN again wherever a number belongs,
//! so a run's files give the numbers the run had, bit for bit.

use serde::de::{self, DeserializeOwned, DeserializeSeed, IntoDeserializer, Visitor};
use serde::forward_to_deserialize_any;
use serde_json::{Number, Value};

/// Parses `text` as `T`, with `null` read as NaN where `T` has a float.
pub fn from_str<T: DeserializeOwned>(text: &str) -> Result<T, serde_json::Error> {
    let value: Value = serde_json::from_str(text)?;
    T::deserialize(NullAsNan(&value))
}

/// A JSON value that deserialises `null` into a float as NaN.
struct NullAsNan<'a>(&'a Value);

fn number<'de, V: Visitor<'de>>(n: &Number, visitor: V) -> Result<V::Value, serde_json::Error> {
    if let Some(u) = n.as_u64() {
        visitor.visit_u64(u)
    } else if let Some(i) = n.as_i64() {
        visitor.visit_i64(i)
    } else {
        visitor.visit_f64(n.as_f64().unwrap_or(f64::NAN))
    }
}

impl<'de, 'a> de::Deserializer<'de> for NullAsNan<'a> {
    type Error = serde_json::Error;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => visitor.visit_unit(),
            Value::Bool(b) => visitor.visit_bool(*b),
            Value::Number(n) => number(n, visitor),
            Value::String(s) => visitor.visit_str(s),
            Value::Array(items) => visitor.visit_seq(Items(items.iter())),
            Value::Object(map) => visitor.visit_map(Fields {
                iter: map.iter(),
                value: None,
            }),
        }
    }

    fn deserialize_f64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => visitor.visit_f64(f64::NAN),
            Value::Number(n) => visitor.visit_f64(n.as_f64().unwrap_or(f64::NAN)),
            _ => self.deserialize_any(visitor),
        }
    }

    fn deserialize_f32<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => visitor.visit_f32(f32::NAN),
            _ => self.deserialize_f64(visitor),
        }
    }

    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => visitor.visit_none(),
            _ => visitor.visit_some(self),
        }
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::String(s) => visitor.visit_enum(s.as_str().into_deserializer()),
            _ => Err(de::Error::custom(
                "expected a unit variant's name (aero writes no other enums in its reports)",
            )),
        }
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        visitor: V,
    ) -> Result<V::Value, Self::Error> {
        visitor.visit_newtype_struct(self)
    }

    forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 char str string bytes byte_buf unit
        unit_struct seq tuple tuple_struct map struct identifier ignored_any
    }
}

struct Items<'a>(std::slice::Iter<'a, Value>);

impl<'de, 'a> de::SeqAccess<'de> for Items<'a> {
    type Error = serde_json::Error;

    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, Self::Error> {
        self.0
            .next()
            .map(|v| seed.deserialize(NullAsNan(v)))
            .transpose()
    }
}

struct Fields<'a> {
    iter: serde_json::map::Iter<'a>,
    value: Option<&'a Value>,
}

impl<'de, 'a> de::MapAccess<'de> for Fields<'a> {
    type Error = serde_json::Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, Self::Error> {
        match self.iter.next() {
            Some((key, value)) => {
                self.value = Some(value);
                let key: de::value::StrDeserializer<'_, serde_json::Error> =
                    key.as_str().into_deserializer();
                seed.deserialize(key).map(Some)
            }
            None => Ok(None),
        }
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(
        &mut self,
        seed: V,
    ) -> Result<V::Value, Self::Error> {
        let value = self
            .value
            .take()
            .ok_or_else(|| de::Error::custom("a value without its key"))?;
        seed.deserialize(NullAsNan(value))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::{Deserialize, Serialize};

    #[derive(Debug, Serialize, Deserialize)]
    struct Inner {
        stderr: f64,
        count: u64,
    }

    #[derive(Debug, Serialize, Deserialize)]
    struct Outer {
        name: String,
        value: f64,
        inner: Inner,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        check: Option<Inner>,
        list: Vec<f64>,
    }

    #[test]
    fn nan_survives_a_round_trip_and_numbers_stay_exact() {
        let v = Outer {
            name: "f1".into(),
            value: 0.1 + 0.2,
            inner: Inner {
                stderr: f64::NAN,
                count: u64::MAX,
            },
            check: None,
            list: vec![f64::NAN, -1.5e-300, 7.0],
        };
        let text = serde_json::to_string(&v).unwrap();
        assert!(text.contains("null"), "{text}");
        let back: Outer = from_str(&text).unwrap();
        assert_eq!(back.name, "f1");
        assert_eq!(back.value.to_bits(), v.value.to_bits());
        assert!(back.inner.stderr.is_nan());
        assert_eq!(back.inner.count, u64::MAX);
        assert!(back.check.is_none());
        assert!(back.list[0].is_nan());
        assert_eq!(back.list[1], -1.5e-300);
        // Still strict about what is not a number.
        assert!(from_str::<Outer>(&text.replace("\"f1\"", "null")).is_err());
    }
}
