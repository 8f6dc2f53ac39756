//! A run log turned into JSON without the arrays a recording already holds: a `follow`
//! recorded live has every step and decision in the file before the run ends, and turning
//! them into JSON again only to skip them cost the writer more than the rest of finishing.
//!
//! [`to_value_without`] serializes a struct or map like `serde_json::to_value`, except that a
//! top-level field named in `left_out` whose array has exactly the given length is not
//! serialized: only its length is kept. A field of another length is serialized as usual, so
//! nothing is lost when fewer were recorded live than the log holds.

use serde::ser::{Impossible, Serialize, SerializeMap, SerializeSeq, SerializeStruct, Serializer};
use serde_json::{Map, Value};
use std::collections::BTreeMap;
use std::fmt::Display;

/// The log as a JSON object, and the lengths of the arrays that were left out.
pub(crate) struct LogHead {
    pub value: Value,
    pub left_out: BTreeMap<String, usize>,
}

/// `log` as a JSON value, without the top-level arrays `left_out` names with their length.
pub(crate) fn to_value_without<T: Serialize + ?Sized>(
    log: &T,
    left_out: &[(&str, usize)],
) -> Result<LogHead, serde_json::Error> {
    log.serialize(HeadSerializer { left_out })
}

struct HeadSerializer<'a> {
    left_out: &'a [(&'a str, usize)],
}

/// The object being built, shared by the struct and map forms.
struct Object<'a> {
    left_out: &'a [(&'a str, usize)],
    map: Map<String, Value>,
    lengths: BTreeMap<String, usize>,
    key: Option<String>,
}

impl Object<'_> {
    fn field<T: Serialize + ?Sized>(
        &mut self,
        key: String,
        value: &T,
    ) -> Result<(), serde_json::Error> {
        let wanted = self.left_out.iter().find(|(k, _)| *k == key).map(|e| e.1);
        if let Some(n) = wanted {
            if value.serialize(Length).ok().flatten() == Some(n) {
                self.lengths.insert(key, n);
                return Ok(());
            }
        }
        self.map.insert(key, serde_json::to_value(value)?);
        Ok(())
    }

    fn end(self) -> LogHead {
        LogHead {
            value: Value::Object(self.map),
            left_out: self.lengths,
        }
    }
}

fn not_an_object<E: serde::ser::Error>(what: impl Display) -> E {
    E::custom(format!("the run log is {what}, not an object"))
}

/// `Serializer` methods that ignore their arguments: `name(argument types) -> T = body;`
/// becomes `fn name(self, _: …) -> Result<T, Self::Error> { body }`.
macro_rules! ignoring_arguments {
    ($($method:ident($($t:ty),*) -> $ret:ty = $body:expr;)*) => {
        $(fn $method(self, $(_: $t),*) -> Result<$ret, Self::Error> {
            $body
        })*
    };
}

impl<'a> Serializer for HeadSerializer<'a> {
    type Ok = LogHead;
    type Error = serde_json::Error;
    type SerializeSeq = Impossible<LogHead, serde_json::Error>;
    type SerializeTuple = Impossible<LogHead, serde_json::Error>;
    type SerializeTupleStruct = Impossible<LogHead, serde_json::Error>;
    type SerializeTupleVariant = Impossible<LogHead, serde_json::Error>;
    type SerializeMap = Object<'a>;
    type SerializeStruct = Object<'a>;
    type SerializeStructVariant = Impossible<LogHead, serde_json::Error>;

    ignoring_arguments! {
        serialize_bool(bool) -> LogHead = Err(not_an_object("a boolean"));
        serialize_i8(i8) -> LogHead = Err(not_an_object("a number"));
        serialize_i16(i16) -> LogHead = Err(not_an_object("a number"));
        serialize_i32(i32) -> LogHead = Err(not_an_object("a number"));
        serialize_i64(i64) -> LogHead = Err(not_an_object("a number"));
        serialize_u8(u8) -> LogHead = Err(not_an_object("a number"));
        serialize_u16(u16) -> LogHead = Err(not_an_object("a number"));
        serialize_u32(u32) -> LogHead = Err(not_an_object("a number"));
        serialize_u64(u64) -> LogHead = Err(not_an_object("a number"));
        serialize_f32(f32) -> LogHead = Err(not_an_object("a number"));
        serialize_f64(f64) -> LogHead = Err(not_an_object("a number"));
        serialize_char(char) -> LogHead = Err(not_an_object("a string"));
        serialize_str(&str) -> LogHead = Err(not_an_object("a string"));
        serialize_bytes(&[u8]) -> LogHead = Err(not_an_object("an array"));
        serialize_none() -> LogHead = Err(not_an_object("null"));
        serialize_unit() -> LogHead = Err(not_an_object("null"));
        serialize_unit_struct(&'static str) -> LogHead = Err(not_an_object("null"));
        serialize_unit_variant(&'static str, u32, &'static str) -> LogHead =
            Err(not_an_object("a string"));
        serialize_seq(Option<usize>) -> Self::SerializeSeq = Err(not_an_object("an array"));
        serialize_tuple(usize) -> Self::SerializeTuple = Err(not_an_object("an array"));
        serialize_tuple_struct(&'static str, usize) -> Self::SerializeTupleStruct =
            Err(not_an_object("an array"));
        serialize_tuple_variant(&'static str, u32, &'static str, usize)
            -> Self::SerializeTupleVariant = Err(not_an_object("an enum"));
        serialize_struct_variant(&'static str, u32, &'static str, usize)
            -> Self::SerializeStructVariant = Err(not_an_object("an enum"));
    }

    fn serialize_some<T: Serialize + ?Sized>(self, value: &T) -> Result<LogHead, Self::Error> {
        value.serialize(self)
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        value: &T,
    ) -> Result<LogHead, Self::Error> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<LogHead, Self::Error> {
        Err(not_an_object("an enum"))
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, Self::Error> {
        Ok(self.object())
    }
    fn serialize_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStruct, Self::Error> {
        Ok(self.object())
    }
}

impl<'a> HeadSerializer<'a> {
    fn object(self) -> Object<'a> {
        Object {
            left_out: self.left_out,
            map: Map::new(),
            lengths: BTreeMap::new(),
            key: None,
        }
    }
}

impl SerializeStruct for Object<'_> {
    type Ok = LogHead;
    type Error = serde_json::Error;
    fn serialize_field<T: Serialize + ?Sized>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), Self::Error> {
        self.field(key.to_string(), value)
    }
    fn end(self) -> Result<LogHead, Self::Error> {
        Ok(Object::end(self))
    }
}

impl SerializeMap for Object<'_> {
    type Ok = LogHead;
    type Error = serde_json::Error;
    fn serialize_key<T: Serialize + ?Sized>(&mut self, key: &T) -> Result<(), Self::Error> {
        match serde_json::to_value(key)? {
            Value::String(k) => self.key = Some(k),
            other => self.key = Some(other.to_string()),
        }
        Ok(())
    }
    fn serialize_value<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Self::Error> {
        let key = self.key.take().ok_or_else(|| {
            <serde_json::Error as serde::ser::Error>::custom("a value without a key")
        })?;
        self.field(key, value)
    }
    fn end(self) -> Result<LogHead, Self::Error> {
        Ok(Object::end(self))
    }
}

/// The length of an array, found without serializing its elements (`None`: not an array).
struct Length;

/// An array being counted.
struct Counting(usize);

impl SerializeSeq for Counting {
    type Ok = Option<usize>;
    type Error = serde_json::Error;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, _: &T) -> Result<(), Self::Error> {
        self.0 += 1;
        Ok(())
    }
    fn end(self) -> Result<Option<usize>, Self::Error> {
        Ok(Some(self.0))
    }
}

impl Serializer for Length {
    type Ok = Option<usize>;
    type Error = serde_json::Error;
    type SerializeSeq = Counting;
    type SerializeTuple = Impossible<Option<usize>, serde_json::Error>;
    type SerializeTupleStruct = Impossible<Option<usize>, serde_json::Error>;
    type SerializeTupleVariant = Impossible<Option<usize>, serde_json::Error>;
    type SerializeMap = Impossible<Option<usize>, serde_json::Error>;
    type SerializeStruct = Impossible<Option<usize>, serde_json::Error>;
    type SerializeStructVariant = Impossible<Option<usize>, serde_json::Error>;

    ignoring_arguments! {
        serialize_bool(bool) -> Option<usize> = Ok(None);
        serialize_i8(i8) -> Option<usize> = Ok(None);
        serialize_i16(i16) -> Option<usize> = Ok(None);
        serialize_i32(i32) -> Option<usize> = Ok(None);
        serialize_i64(i64) -> Option<usize> = Ok(None);
        serialize_u8(u8) -> Option<usize> = Ok(None);
        serialize_u16(u16) -> Option<usize> = Ok(None);
        serialize_u32(u32) -> Option<usize> = Ok(None);
        serialize_u64(u64) -> Option<usize> = Ok(None);
        serialize_f32(f32) -> Option<usize> = Ok(None);
        serialize_f64(f64) -> Option<usize> = Ok(None);
        serialize_char(char) -> Option<usize> = Ok(None);
        serialize_str(&str) -> Option<usize> = Ok(None);
        serialize_bytes(&[u8]) -> Option<usize> = Ok(None);
        serialize_none() -> Option<usize> = Ok(None);
        serialize_unit() -> Option<usize> = Ok(None);
        serialize_unit_struct(&'static str) -> Option<usize> = Ok(None);
        serialize_unit_variant(&'static str, u32, &'static str) -> Option<usize> = Ok(None);
        serialize_seq(Option<usize>) -> Counting = Ok(Counting(0));
        serialize_tuple(usize) -> Self::SerializeTuple = Err(not_counted());
        serialize_tuple_struct(&'static str, usize) -> Self::SerializeTupleStruct =
            Err(not_counted());
        serialize_tuple_variant(&'static str, u32, &'static str, usize)
            -> Self::SerializeTupleVariant = Err(not_counted());
        serialize_map(Option<usize>) -> Self::SerializeMap = Err(not_counted());
        serialize_struct(&'static str, usize) -> Self::SerializeStruct = Err(not_counted());
        serialize_struct_variant(&'static str, u32, &'static str, usize)
            -> Self::SerializeStructVariant = Err(not_counted());
    }

    fn serialize_some<T: Serialize + ?Sized>(self, _: &T) -> Result<Option<usize>, Self::Error> {
        Ok(None)
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        value: &T,
    ) -> Result<Option<usize>, Self::Error> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<Option<usize>, Self::Error> {
        Ok(None)
    }
}

fn not_counted() -> serde_json::Error {
    serde::ser::Error::custom("not an array")
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[derive(serde::Serialize)]
    struct Log {
        status: &'static str,
        steps: Vec<u32>,
        decisions: Vec<u32>,
        #[serde(flatten)]
        extra: BTreeMap<String, Value>,
    }

    #[test]
    fn arrays_of_the_given_length_are_left_out_and_counted() {
        let log = Log {
            status: "closed",
            steps: vec![1, 2, 3],
            decisions: vec![7],
            extra: BTreeMap::from([("seed".to_string(), json!(4))]),
        };
        let head = to_value_without(&log, &[("steps", 3), ("decisions", 2)]).unwrap();
        // steps left out (3 recorded live), decisions kept (only 2 were, the log has 1)
        assert_eq!(
            head.value,
            json!({"status": "closed", "decisions": [7], "seed": 4})
        );
        assert_eq!(head.left_out, BTreeMap::from([("steps".to_string(), 3)]));
        // Nothing to leave out: the same value as serde_json gives.
        let all = to_value_without(&log, &[]).unwrap();
        assert_eq!(all.value, serde_json::to_value(&log).unwrap());
        assert!(all.left_out.is_empty());
    }

    #[test]
    fn a_log_that_is_not_an_object_is_an_error() {
        let e = to_value_without(&vec![1, 2], &[]).err().unwrap();
        assert!(e.to_string().contains("not an object"), "{e}");
        assert!(to_value_without(&json!({"steps": 5}), &[("steps", 0)])
            .unwrap()
            .left_out
            .is_empty());
    }
}
