//! ROS 2 type-description hashes (REP-2011, `RIHS01_…`), which rmw_zenoh puts in the last
//! segment of every key expression: a ROS 2 node subscribes to `<domain>/<topic>/<type>/<hash>`
//! exactly, so a publisher that wants to be heard must send the same hash.
//!
//! The hash is SHA-256 over a canonical JSON form of the type's description: its fields
//! (name, type id, array capacity, string bound, nested type), then every type it refers to,
//! each once, sorted by name. Comments, default values and constants are not part of it. The
//! JSON is written as Python's `json.dumps` writes it by default (`", "` and `": "`
//! separators, keys in the order below), which is how the ROS 2 tools compute it.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use sha2::{Digest, Sha256};

use crate::msg::Definition;

/// Why a definition has no type hash.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("type hash of {type_name}: {reason}")]
pub struct TypeHashError {
    pub type_name: String,
    pub reason: String,
}

/// Field type ids of `type_description_interfaces/msg/FieldType`.
const NESTED_TYPE: u8 = 1;
/// Added to an element type id for a fixed array, a bounded and an unbounded sequence.
const ARRAY: u8 = 48;
const BOUNDED_SEQUENCE: u8 = 96;
const UNBOUNDED_SEQUENCE: u8 = 144;
const STRING: u8 = 17;
const WSTRING: u8 = 18;
const BOUNDED_STRING: u8 = 21;
const BOUNDED_WSTRING: u8 = 22;

/// `string`, `string<=N`, `wstring`, `wstring<=N`: the type id and the bound's digits.
fn string_type(element: &str) -> Option<(u8, Option<&str>)> {
    match element {
        "string" => Some((STRING, None)),
        "wstring" => Some((WSTRING, None)),
        _ => {
            if let Some(n) = element.strip_prefix("string<=") {
                Some((BOUNDED_STRING, Some(n)))
            } else {
                element
                    .strip_prefix("wstring<=")
                    .map(|n| (BOUNDED_WSTRING, Some(n)))
            }
        }
    }
}

fn primitive_id(name: &str) -> Option<u8> {
    Some(match name {
        "int8" => 2,
        "uint8" => 3,
        "int16" => 4,
        "uint16" => 5,
        "int32" => 6,
        "uint32" => 7,
        "int64" => 8,
        "uint64" => 9,
        "float32" => 10,
        "float64" => 11,
        "bool" => 15,
        "byte" => 16,
        _ => return None,
    })
}

/// One field as the type description holds it.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Field {
    name: String,
    type_id: u8,
    capacity: u64,
    string_capacity: u64,
    nested_type_name: String,
}

/// `pkg/msg/Name` of a field type written `pkg/Name`, `pkg/msg/Name` or (same package) `Name`.
fn full_name(written: &str, package: &str) -> String {
    match written.split('/').collect::<Vec<_>>().as_slice() {
        [name] => format!("{package}/msg/{name}"),
        [pkg, name] => format!("{pkg}/msg/{name}"),
        _ => written.to_string(),
    }
}

/// The fields of a `.msg` text (comments, constants and default values dropped).
fn fields(def: &Definition) -> Result<Vec<Field>, TypeHashError> {
    let err = |reason: String| TypeHashError {
        type_name: def.name.to_string(),
        reason,
    };
    let package = def.name.split('/').next().unwrap_or_default();
    let mut out = Vec::new();
    for raw in def.text.lines() {
        let line = raw.split('#').next().unwrap_or_default().trim();
        if line.is_empty() {
            continue;
        }
        let mut words = line.split_whitespace();
        let (Some(ty), Some(name)) = (words.next(), words.next()) else {
            return Err(err(format!("cannot read the field line {raw:?}")));
        };
        if name.contains('=') || words.clone().next().is_some_and(|w| w.starts_with('=')) {
            continue; // a constant
        }
        // `type[N]`, `type[<=N]`, `type[]`
        let (element, array) = match ty.split_once('[') {
            Some((element, rest)) => {
                let inner = rest
                    .strip_suffix(']')
                    .ok_or_else(|| err(format!("malformed array type {ty:?}")))?;
                let parse = |s: &str| {
                    s.parse::<u64>()
                        .map_err(|_| err(format!("malformed array bound in {ty:?}")))
                };
                let array = if inner.is_empty() {
                    (UNBOUNDED_SEQUENCE, 0)
                } else if let Some(n) = inner.strip_prefix("<=") {
                    (BOUNDED_SEQUENCE, parse(n)?)
                } else {
                    (ARRAY, parse(inner)?)
                };
                (element, Some(array))
            }
            None => (ty, None),
        };
        let (type_id, string_capacity, nested_type_name) = if let Some(id) = primitive_id(element) {
            (id, 0, String::new())
        } else if let Some((id, bound)) = string_type(element) {
            let capacity = match bound {
                Some(n) => n
                    .parse()
                    .map_err(|_| err(format!("malformed string bound in {ty:?}")))?,
                None => 0,
            };
            (id, capacity, String::new())
        } else if matches!(element, "char" | "wchar" | "time" | "duration") {
            return Err(err(format!("field type {element:?} is not supported")));
        } else {
            (NESTED_TYPE, 0, full_name(element, package))
        };
        let (offset, capacity) = array.unwrap_or((0, 0));
        out.push(Field {
            name: name.to_string(),
            type_id: type_id + offset,
            capacity,
            string_capacity,
            nested_type_name,
        });
    }
    if out.is_empty() {
        // rosidl gives an empty message one placeholder member
        out.push(Field {
            name: "structure_needs_at_least_one_member".into(),
            type_id: primitive_id("uint8").expect("uint8"),
            capacity: 0,
            string_capacity: 0,
            nested_type_name: String::new(),
        });
    }
    Ok(out)
}

/// Python's `json.dumps` of a string (ASCII names only: escape what is not plain).
fn json_string(s: &str, out: &mut String) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 || (c as u32) > 0x7e => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
}

fn json_description(type_name: &str, fields: &[Field], out: &mut String) {
    out.push_str("{\"type_name\": ");
    json_string(type_name, out);
    out.push_str(", \"fields\": [");
    for (i, f) in fields.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        out.push_str("{\"name\": ");
        json_string(&f.name, out);
        let _ = write!(
            out,
            ", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \
             \"nested_type_name\": ",
            f.type_id, f.capacity, f.string_capacity
        );
        json_string(&f.nested_type_name, out);
        out.push_str("}}");
    }
    out.push_str("]}");
}

/// The canonical JSON the hash is taken over (exposed for tests and debugging).
pub fn hashable_json(def: &Definition) -> Result<String, TypeHashError> {
    let mut referenced = BTreeMap::new();
    fn visit(
        d: &Definition,
        referenced: &mut BTreeMap<&'static str, Vec<Field>>,
    ) -> Result<(), TypeHashError> {
        for dep in d.dependencies {
            if !referenced.contains_key(dep.name) {
                referenced.insert(dep.name, fields(dep)?);
                visit(dep, referenced)?;
            }
        }
        Ok(())
    }
    visit(def, &mut referenced)?;
    let own = fields(def)?;
    // Every nested type must be among the dependencies (else the hash would silently differ).
    for (name, fs) in
        std::iter::once((def.name, &own)).chain(referenced.iter().map(|(n, f)| (*n, f)))
    {
        for f in fs.iter().filter(|f| !f.nested_type_name.is_empty()) {
            if !referenced.contains_key(f.nested_type_name.as_str()) {
                return Err(TypeHashError {
                    type_name: def.name.to_string(),
                    reason: format!(
                        "{name} refers to {} (field {}), which is not among its dependencies",
                        f.nested_type_name, f.name
                    ),
                });
            }
        }
    }
    let mut out = String::from("{\"type_description\": ");
    json_description(def.name, &own, &mut out);
    out.push_str(", \"referenced_type_descriptions\": [");
    for (i, (name, fs)) in referenced.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        json_description(name, fs, &mut out);
    }
    out.push_str("]}");
    Ok(out)
}

/// The REP-2011 hash of a message type, `RIHS01_` and 64 hex digits.
pub fn rihs01(def: &Definition) -> Result<String, TypeHashError> {
    let digest = Sha256::digest(hashable_json(def)?.as_bytes());
    let mut out = String::from("RIHS01_");
    for b in digest {
        let _ = write!(out, "{b:02x}");
    }
    Ok(out)
}

/// The DDS-mangled type name rmw_zenoh's key expressions use: `pkg::msg::dds_::Name_`.
pub fn dds_type_name(def: &Definition) -> String {
    let mut parts: Vec<&str> = def.name.split('/').collect();
    let name = parts.pop().unwrap_or_default();
    format!("{}::dds_::{name}_", parts.join("::"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{self, RosMessage};

    // Checked against an independent implementation (rosbags' `Typestore.hash_rihs01` with
    // its ROS 2 Jazzy store); `crates/ros/tests/type_hashes.py` checks every type of the crate.
    #[test]
    fn standard_types_hash_as_ros2_does() {
        assert_eq!(
            rihs01(&msg::PoseStamped::DEFINITION).unwrap(),
            "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
        );
        assert_eq!(
            rihs01(&msg::Image::DEFINITION).unwrap(),
            "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47"
        );
    }

    #[test]
    fn the_hash_is_over_fields_not_text() {
        let base = Definition {
            name: "demo_msgs/msg/A",
            text: "float64 x\nuint32[] n\n",
            dependencies: &[],
        };
        let commented = Definition {
            text: "# a comment\nfloat64 x 1.5  # a default\nint32 C=3\nuint32[] n\n",
            ..base
        };
        let renamed = Definition {
            text: "float64 y\nuint32[] n\n",
            ..base
        };
        let h = rihs01(&base).unwrap();
        assert_eq!(h, rihs01(&commented).unwrap());
        assert_ne!(h, rihs01(&renamed).unwrap());
        assert!(hashable_json(&base).unwrap().contains(
            "{\"name\": \"n\", \"type\": {\"type_id\": 151, \"capacity\": 0, \
             \"string_capacity\": 0, \"nested_type_name\": \"\"}}"
        ));
    }

    #[test]
    fn bad_definitions_are_errors_naming_the_type() {
        let missing = Definition {
            name: "demo_msgs/msg/B",
            text: "demo_msgs/Other o\n",
            dependencies: &[],
        };
        let e = rihs01(&missing).unwrap_err();
        assert!(e.to_string().contains("demo_msgs/msg/B"), "{e}");
        assert!(e.reason.contains("demo_msgs/msg/Other"), "{e}");
        let bad = Definition {
            text: "float64[x] v\n",
            ..missing
        };
        assert!(rihs01(&bad).is_err());
    }

    #[test]
    fn dds_names_are_mangled_as_rmw_zenoh_does() {
        assert_eq!(
            dds_type_name(&msg::PoseStamped::DEFINITION),
            "geometry_msgs::msg::dds_::PoseStamped_"
        );
    }
}
