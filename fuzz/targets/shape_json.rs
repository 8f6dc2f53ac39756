//! Shape JSON files (`ShapeSpec` as `Object::from_json_file` reads it, then built) and the
//! short shape strings of `--shape`: any text. A built object answers queries with finite
//! distances.

use activetouch_sim::geometry::ShapeSpec;

pub fn run(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(spec) = serde_json::from_str::<ShapeSpec>(text) {
        if let Ok(object) = spec.build() {
            let d = object.signed_distance_mm(nalgebra::Point2::new(0.0, 0.0));
            assert!(!d.is_nan());
        }
    }
    if let Ok(Some(spec)) = ShapeSpec::parse_short(text) {
        let _ = spec.build();
    }
}
