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

macro_rules! not_objects {
    ($($method:ident($($t:ty),*) $what:literal;)*) => {
        $(fn $method(self, $(_: $t),*) -> Result<Self::Ok, Self::Error> {
            Err(not_an_object($what))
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

    not_objects! {
        serialize_bool(bool) "a boolean";
        serialize_i8(i8) "a number";
        serialize_i16(i16) "a number";
        serialize_i32(i32) "a number";
        serialize_i64(i64) "a number";
        serialize_u8(u8) "a number";
        serialize_u16(u16) "a number";
        serialize_u32(u32) "a number";
        serialize_u64(u64) "a number";
        serialize_f32(f32) "a number";
        serialize_f64(f64) "a number";
        serialize_char(char) "a string";
        serialize_str(&str) "a string";
        serialize_bytes(&[u8]) "an array";
        serialize_none() "null";
        serialize_unit() "null";
        serialize_unit_struct(&'static str) "null";
        serialize_unit_variant(&'static str, u32, &'static str) "a string";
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
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, Self::Error> {
        Err(not_an_object("an array"))
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, Self::Error> {
        Err(not_an_object("an array"))
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, Self::Error> {
        Err(not_an_object("an array"))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, Self::Error> {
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
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, Self::Error> {
        Err(not_an_object("an enum"))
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

macro_rules! not_arrays {
    ($($method:ident($($t:ty),*);)*) => {
        $(fn $method(self, $(_: $t),*) -> Result<Option<usize>, serde_json::Error> {
            Ok(None)
        })*
    };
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

    not_arrays! {
        serialize_bool(bool);
        serialize_i8(i8);
        serialize_i16(i16);
        serialize_i32(i32);
        serialize_i64(i64);
        serialize_u8(u8);
        serialize_u16(u16);
        serialize_u32(u32);
        serialize_u64(u64);
        serialize_f32(f32);
        serialize_f64(f64);
        serialize_char(char);
        serialize_str(&str);
        serialize_bytes(&[u8]);
        serialize_none();
        serialize_unit();
        serialize_unit_struct(&'static str);
        serialize_unit_variant(&'static str, u32, &'static str);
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
    fn serialize_seq(self, _: Option<usize>) -> Result<Counting, Self::Error> {
        Ok(Counting(0))
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, Self::Error> {
        Err(serde::ser::Error::custom("not counted"))
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, Self::Error> {
        Err(serde::ser::Error::custom("not counted"))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, Self::Error> {
        Err(serde::ser::Error::custom("not counted"))
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, Self::Error> {
        Err(serde::ser::Error::custom("not counted"))
    }
    fn serialize_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStruct, Self::Error> {
        Err(serde::ser::Error::custom("not counted"))
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, Self::Error> {
        Err(serde::ser::Error::custom("not counted"))
    }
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
