//! Replays the fuzz target of the shape decoders (shape JSON files, `--shape` strings) on
//! stable: the shapes of `fixtures/shapes/`, the checked-in corpus and regressions, and
//! mutations of them (see `fuzz/replay.rs`); plus linear parsing time.

#[path = "../../../fuzz/replay.rs"]
mod replay;

#[path = "../../../fuzz/targets/shape_json.rs"]
mod shape_json_target;

use activetouch_sim::geometry::ShapeSpec;
use std::path::Path;

fn shape_seeds() -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/shapes");
    let mut seeds: Vec<Vec<u8>> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .map(|p| std::fs::read(p).unwrap())
        .collect();
    seeds.sort();
    assert!(!seeds.is_empty(), "no shapes in {}", dir.display());
    seeds.extend(
        [
            "disk:radius=20,x=5",
            "ellipse:a=30,b=20,rot=15",
            "circle:r=10",
            "tape_dispenser",
        ]
        .map(|s| s.as_bytes().to_vec()),
    );
    seeds
}

#[test]
fn shape_json_target_replays_its_corpus() {
    replay::replay("shape_json", shape_json_target::run, &shape_seeds());
}

#[test]
fn shape_parsing_time_is_linear_in_the_input() {
    replay::assert_linear_time(
        "polygon shape JSON",
        |n| {
            // a closed star-free polygon: points on a circle, the first repeated last
            let mut vertices: Vec<String> = (0..n)
                .map(|i| {
                    let a = std::f64::consts::TAU * i as f64 / n as f64;
                    format!("[{:.6}, {:.6}]", 50.0 * a.cos(), 50.0 * a.sin())
                })
                .collect();
            vertices.push(vertices[0].clone());
            format!(
                r#"{{"type": "polygon", "units": "mm", "vertices_mm": [{}]}}"#,
                vertices.join(", ")
            )
            .into_bytes()
        },
        |b| {
            serde_json::from_slice::<ShapeSpec>(b).unwrap();
        },
    );
}

/// A polygon of more vertices than the geometry handles (100 000) is refused by its count, with
/// a message saying so, rather than built.
#[test]
fn a_polygon_of_too_many_vertices_is_refused() {
    let n = 100_001;
    // closed: the first vertex repeated at the end
    let vertices: Vec<String> = (0..=n)
        .map(|i| {
            let a = std::f64::consts::TAU * (i % n) as f64 / n as f64;
            format!("[{:.6}, {:.6}]", 50.0 * a.cos(), 50.0 * a.sin())
        })
        .collect();
    let text = format!(
        r#"{{"type": "polygon", "units": "mm", "vertices_mm": [{}]}}"#,
        vertices.join(", ")
    );
    let spec: ShapeSpec = serde_json::from_str(&text).unwrap();
    let err = spec.build().unwrap_err().to_string();
    assert!(err.contains("more than 100000 vertices"), "{err}");
}
