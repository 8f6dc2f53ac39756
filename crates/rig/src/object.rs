//! The one object loader: a short form (`disk:radius=20`) or a JSON shape file.

use crate::RigError;
use activetouch_sim::{Object, ShapeSpec};
use std::path::Path;

/// The short forms and the keys each takes (`x`, `y` are the centre, mm).
pub const SHORT_FORMS: &[(&[&str], &[&str], &str)] = &[
    (
        &["disk", "circle"],
        &["radius", "r", "x", "y"],
        "disk:radius=20",
    ),
    (
        &["ellipse"],
        &["a", "b", "rot", "x", "y"],
        "ellipse:a=40,b=25[,rot=30]",
    ),
    (
        &["rect", "rounded_rectangle"],
        &["w", "h", "r", "rot", "x", "y"],
        "rect:w=80,h=40[,r=5]",
    ),
    (&["tape", "tape_dispenser"], &["rot", "x", "y"], "tape"),
];

fn forms() -> String {
    SHORT_FORMS
        .iter()
        .map(|(_, _, example)| *example)
        .collect::<Vec<_>>()
        .join(", ")
}

/// Loads `--object` / `object = …`: a short form, checked key by key, or a shape file.
pub fn load(text: &str) -> Result<Object, RigError> {
    let (kind, args) = text.split_once(':').unwrap_or((text, ""));
    if let Some((_, keys, example)) = SHORT_FORMS
        .iter()
        .find(|(names, _, _)| names.contains(&kind))
    {
        for part in args.split(',').filter(|p| !p.trim().is_empty()) {
            let key = part.split_once('=').map_or(part, |(k, _)| k).trim();
            if !keys.contains(&key) {
                return Err(RigError::config(format!(
                    "object `{text}`: unknown key `{key}` for {kind} (its keys are {}; e.g. {example})",
                    keys.join(", ")
                )));
            }
        }
        let spec = ShapeSpec::parse_short(text)
            .map_err(|e| RigError::config(format!("object `{text}`: {e}")))?
            .ok_or_else(|| RigError::config(format!("object `{text}`: not a short form")))?;
        return spec
            .build()
            .map_err(|e| RigError::config(format!("object `{text}`: {e}")));
    }
    let path = Path::new(text);
    if !path.exists() {
        return Err(RigError::config(format!(
            "object `{text}` is neither a short form ({}) nor an existing shape file (JSON)",
            forms()
        )));
    }
    Object::from_json_file(path).map_err(|e| RigError::config(format!("object {text}: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_forms_refuse_unknown_keys_and_list_the_accepted_ones() {
        assert!(load("disk:radius=20").is_ok());
        assert!(load("ellipse:a=40,b=25,rot=30").is_ok());
        let e = load("disk:radius=20,radus=30").unwrap_err().to_string();
        assert!(
            e.contains("unknown key `radus`") && e.contains("radius, r, x, y"),
            "{e}"
        );
        let e = load("ellipse:a=40,b=25,c=3").unwrap_err().to_string();
        assert!(
            e.contains("unknown key `c`") && e.contains("a, b, rot"),
            "{e}"
        );
        let e = load("blob").unwrap_err().to_string();
        assert!(e.contains("disk:radius=20") && e.contains("tape"), "{e}");
    }
}
