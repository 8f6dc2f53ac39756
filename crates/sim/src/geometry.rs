//! Planar object geometry: the top face of an object lying on the table, as seen from above
//! (the work-object frame: x/y in mm, the object's top face in the plane z = 0).
//!
//! Every object is a closed region bounded by one outline. Straight edges (half-planes) and disks
//! are exact; ellipses, rounded rectangles, the tape dispenser and user polygons are closed CCW
//! polylines queried with parry2d (BVH point projection). Queries answer, for a point `p`:
//! the nearest boundary point, the signed distance (**positive inside the object**), the edge
//! tangent angle (the boundary direction with the object on its **left**, i.e. counter-clockwise
//! traversal) and the local signed curvature (positive where the outline is convex).

use nalgebra::{Point2, Vector2};
use parry2d::shape::Polyline;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Why an object description was refused.
#[derive(Debug, thiserror::Error)]
pub enum GeometryError {
    #[error("{what}: {reason}")]
    Invalid { what: String, reason: String },
    #[error("reading shape file {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("parsing shape file {path}: {source}")]
    Json {
        path: String,
        #[source]
        source: serde_json::Error,
    },
}

fn invalid(what: &str, reason: impl Into<String>) -> GeometryError {
    GeometryError::Invalid {
        what: what.to_string(),
        reason: reason.into(),
    }
}

/// Longest allowed polyline segment when analytic outlines (ellipses, arcs) are discretised.
const MAX_SEGMENT_MM: f64 = 0.25;
/// Arc-length half-window over which polygon curvature is estimated (mm).
pub const CURVATURE_WINDOW_MM: f64 = 1.0;
/// Sensible object sizes (bounding-box extent, mm): catches files written in metres or microns.
const MIN_EXTENT_MM: f64 = 2.0;
const MAX_EXTENT_MM: f64 = 2000.0;
const MAX_VERTICES: usize = 100_000;

/// What the boundary looks like at the point nearest to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundaryQuery {
    /// Nearest point of the outline (mm, world frame).
    pub nearest_mm: Point2<f64>,
    /// Distance to the outline, positive when the query point is inside (on) the object (mm).
    pub signed_distance_mm: f64,
    /// Direction of the outline at the nearest point, with the object on its left (degrees in
    /// [0, 360), world frame). Moving along `tangent_angle_deg + 90°` goes into the object.
    pub tangent_angle_deg: f64,
    /// Signed curvature (1/mm) of the outline near the nearest point: 1/radius, positive convex,
    /// negative concave, 0 straight; for polygons the mean turning over ±1 mm of arc length.
    pub curvature_per_mm: f64,
}

#[derive(Debug, Clone)]
enum Boundary {
    HalfPlane {
        point: Point2<f64>,
        /// Unit normal pointing into the object.
        inward: Vector2<f64>,
    },
    Disk {
        center: Point2<f64>,
        radius: f64,
    },
    Polygon(PolygonBoundary),
}

#[derive(Debug, Clone)]
struct PolygonBoundary {
    polyline: Polyline,
    /// CCW vertices (not repeated at the end).
    vertices: Vec<Point2<f64>>,
    /// Cumulative arc length at each vertex (len = n + 1; last = perimeter).
    arc: Vec<f64>,
}

/// A rigid object whose top face lies in the plane z = 0.
#[derive(Debug, Clone)]
pub struct Object {
    name: String,
    boundary: Boundary,
}

/// Wraps degrees into [0, 360).
pub fn wrap_deg_360(angle_deg: f64) -> f64 {
    let a = angle_deg.rem_euclid(360.0);
    if a >= 360.0 {
        0.0
    } else {
        a
    }
}

/// Wraps degrees into (-180, 180].
pub fn wrap_deg_180(angle_deg: f64) -> f64 {
    let a = wrap_deg_360(angle_deg);
    if a > 180.0 {
        a - 360.0
    } else {
        a
    }
}

fn check_finite_positive(what: &str, value: f64) -> Result<(), GeometryError> {
    if !(value.is_finite() && value > 0.0) {
        return Err(invalid(
            what,
            format!("must be a positive number of mm, got {value}"),
        ));
    }
    Ok(())
}

fn check_point(what: &str, p: [f64; 2]) -> Result<Point2<f64>, GeometryError> {
    if !(p[0].is_finite() && p[1].is_finite()) {
        return Err(invalid(what, format!("non-finite coordinates {p:?}")));
    }
    Ok(Point2::new(p[0], p[1]))
}

fn rotate(v: Vector2<f64>, angle_deg: f64) -> Vector2<f64> {
    let (s, c) = angle_deg.to_radians().sin_cos();
    Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

impl Object {
    pub fn name(&self) -> &str {
        &self.name
    }

    /// A straight edge: the half-plane to the left of the line through `point_mm` with direction
    /// `tangent_angle_deg` (the training stimulus of the edge datasets).
    pub fn straight_edge(
        point_mm: [f64; 2],
        tangent_angle_deg: f64,
    ) -> Result<Self, GeometryError> {
        let point = check_point("straight edge point", point_mm)?;
        if !tangent_angle_deg.is_finite() {
            return Err(invalid("straight edge angle", "must be finite"));
        }
        let t = rotate(Vector2::x(), tangent_angle_deg);
        Ok(Self {
            name: format!("edge@{tangent_angle_deg}deg"),
            boundary: Boundary::HalfPlane {
                point,
                inward: Vector2::new(-t.y, t.x),
            },
        })
    }

    /// A disk of `radius_mm` centred at `center_mm`.
    pub fn disk(center_mm: [f64; 2], radius_mm: f64) -> Result<Self, GeometryError> {
        check_finite_positive("disk radius_mm", radius_mm)?;
        let center = check_point("disk center_mm", center_mm)?;
        check_extent("disk", 2.0 * radius_mm)?;
        Ok(Self {
            name: format!("disk r={radius_mm}mm"),
            boundary: Boundary::Disk {
                center,
                radius: radius_mm,
            },
        })
    }

    /// An ellipse with semi-axes `(a, b)` mm, rotated by `rotation_deg` about its centre.
    pub fn ellipse(
        center_mm: [f64; 2],
        semi_axes_mm: [f64; 2],
        rotation_deg: f64,
    ) -> Result<Self, GeometryError> {
        check_finite_positive("ellipse semi_axes_mm[0]", semi_axes_mm[0])?;
        check_finite_positive("ellipse semi_axes_mm[1]", semi_axes_mm[1])?;
        let c = check_point("ellipse center_mm", center_mm)?;
        if !rotation_deg.is_finite() {
            return Err(invalid("ellipse rotation_deg", "must be finite"));
        }
        let [a, b] = semi_axes_mm;
        let perimeter = PI * (3.0 * (a + b) - ((3.0 * a + b) * (a + 3.0 * b)).sqrt());
        let n = ((perimeter / MAX_SEGMENT_MM).ceil() as usize).clamp(64, MAX_VERTICES);
        let vertices = (0..n)
            .map(|i| {
                let t = 2.0 * PI * i as f64 / n as f64;
                c + rotate(Vector2::new(a * t.cos(), b * t.sin()), rotation_deg)
            })
            .collect();
        Self::polygon_named(format!("ellipse {a}x{b}mm"), vertices)
    }

    /// A rectangle `size_mm = [width, height]` with every corner rounded to `corner_radius_mm`
    /// (0 gives sharp corners), rotated by `rotation_deg`.
    pub fn rounded_rectangle(
        center_mm: [f64; 2],
        size_mm: [f64; 2],
        corner_radius_mm: f64,
        rotation_deg: f64,
    ) -> Result<Self, GeometryError> {
        check_finite_positive("rounded rectangle size_mm[0]", size_mm[0])?;
        check_finite_positive("rounded rectangle size_mm[1]", size_mm[1])?;
        let c = check_point("rounded rectangle center_mm", center_mm)?;
        if !(corner_radius_mm.is_finite() && corner_radius_mm >= 0.0) {
            return Err(invalid(
                "rounded rectangle corner_radius_mm",
                format!("must be a non-negative number, got {corner_radius_mm}"),
            ));
        }
        if 2.0 * corner_radius_mm > size_mm[0].min(size_mm[1]) + 1e-9 {
            return Err(invalid(
                "rounded rectangle corner_radius_mm",
                "must be at most half the shorter side",
            ));
        }
        let [w, h] = [size_mm[0] / 2.0, size_mm[1] / 2.0];
        let corners: Vec<Point2<f64>> = [[-w, -h], [w, -h], [w, h], [-w, h]]
            .iter()
            .map(|q| c + rotate(Vector2::new(q[0], q[1]), rotation_deg))
            .collect();
        let vertices = fillet_polygon(&corners, &[corner_radius_mm; 4])?;
        Self::polygon_named(
            format!("rounded rectangle {}x{}mm", size_mm[0], size_mm[1]),
            vertices,
        )
    }

    /// The asymmetric object of the angle/position paper (a "sellotape holder" seen from the
    /// side), designed here: about 115 mm long and 55 mm high, one large convex sweep over the
    /// tape roll (radius 25 mm), a rear (radii 20, 10, 8 mm), a sharp cutter nose (radius 2 mm)
    /// with a concave notch under it (radius 3 mm) and a front foot (radius 4 mm). The outline is
    /// given by the control vertices of [`TAPE_DISPENSER_VERTICES_MM`] filleted with
    /// [`TAPE_DISPENSER_RADII_MM`], then placed at `center_mm` (the control polygon's bounding-box
    /// centre goes there) and rotated by `rotation_deg`.
    pub fn tape_dispenser(center_mm: [f64; 2], rotation_deg: f64) -> Result<Self, GeometryError> {
        let c = check_point("tape dispenser center_mm", center_mm)?;
        let pts: Vec<Point2<f64>> = TAPE_DISPENSER_VERTICES_MM
            .iter()
            .map(|p| Point2::new(p[0], p[1]))
            .collect();
        let (min, max) = bbox(&pts);
        let mid = Point2::from((min.coords + max.coords) / 2.0);
        let placed: Vec<Point2<f64>> = pts
            .iter()
            .map(|p| c + rotate(p - mid, rotation_deg))
            .collect();
        let vertices = fillet_polygon(&placed, &TAPE_DISPENSER_RADII_MM)?;
        Self::polygon_named("tape dispenser".to_string(), vertices)
    }

    /// A closed polygon from its vertices in mm (either orientation; the last vertex may repeat
    /// the first). Refuses fewer than 3 vertices, repeated points, zero area,
    /// self-intersections and implausible sizes.
    pub fn polygon(vertices_mm: &[[f64; 2]]) -> Result<Self, GeometryError> {
        let mut vertices = Vec::with_capacity(vertices_mm.len());
        for (i, v) in vertices_mm.iter().enumerate() {
            vertices.push(check_point(&format!("polygon vertex {i}"), *v)?);
        }
        if vertices.len() >= 2 && (vertices[0] - vertices[vertices.len() - 1]).norm() < 1e-9 {
            vertices.pop();
        }
        Self::polygon_named("polygon".to_string(), vertices)
    }

    fn polygon_named(name: String, mut vertices: Vec<Point2<f64>>) -> Result<Self, GeometryError> {
        let what = name.as_str();
        if vertices.len() < 3 {
            return Err(invalid(
                what,
                format!("needs at least 3 vertices, got {}", vertices.len()),
            ));
        }
        if vertices.len() > MAX_VERTICES {
            return Err(invalid(what, format!("more than {MAX_VERTICES} vertices")));
        }
        let n = vertices.len();
        for i in 0..n {
            let len = (vertices[(i + 1) % n] - vertices[i]).norm();
            if len < 1e-6 {
                return Err(invalid(
                    what,
                    format!(
                        "vertices {i} and {} coincide (zero-length edge)",
                        (i + 1) % n
                    ),
                ));
            }
        }
        let (min, max) = bbox(&vertices);
        check_extent(what, (max - min).max())?;
        let area = signed_area(&vertices);
        if area.abs() < 1e-6 * (max - min).max().powi(2) {
            return Err(invalid(what, "encloses no area (all vertices on a line?)"));
        }
        if area < 0.0 {
            vertices.reverse();
        }
        if let Some((i, j)) = find_self_intersection(&vertices) {
            return Err(invalid(
                what,
                format!("is self-intersecting: edge {i} crosses edge {j}"),
            ));
        }
        let mut arc = Vec::with_capacity(n + 1);
        arc.push(0.0);
        for i in 0..n {
            let len = (vertices[(i + 1) % n] - vertices[i]).norm();
            arc.push(arc[i] + len);
        }
        let points: Vec<parry2d::math::Point<f32>> = vertices
            .iter()
            .map(|p| parry2d::math::Point::new(p.x as f32, p.y as f32))
            .collect();
        let indices: Vec<[u32; 2]> = (0..n as u32).map(|i| [i, (i + 1) % n as u32]).collect();
        let polyline = Polyline::new(points, Some(indices));
        Ok(Self {
            name,
            boundary: Boundary::Polygon(PolygonBoundary {
                polyline,
                vertices,
                arc,
            }),
        })
    }

    /// Reads an object from a JSON shape file (see [`ShapeSpec`]).
    pub fn from_json_file(path: &std::path::Path) -> Result<Self, GeometryError> {
        let text = std::fs::read_to_string(path).map_err(|source| GeometryError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let spec: ShapeSpec =
            serde_json::from_str(&text).map_err(|source| GeometryError::Json {
                path: path.display().to_string(),
                source,
            })?;
        spec.build().map_err(|e| match e {
            GeometryError::Invalid { what, reason } => GeometryError::Invalid {
                what: format!("{} ({what})", path.display()),
                reason,
            },
            other => other,
        })
    }

    /// The outline as a closed list of points (for plotting); a disk or edge is sampled.
    pub fn outline_mm(&self) -> Vec<[f64; 2]> {
        match &self.boundary {
            Boundary::HalfPlane { point, inward } => {
                let t = Vector2::new(inward.y, -inward.x);
                vec![
                    [point.x - 100.0 * t.x, point.y - 100.0 * t.y],
                    [point.x + 100.0 * t.x, point.y + 100.0 * t.y],
                ]
            }
            Boundary::Disk { center, radius } => (0..=360)
                .map(|i| {
                    let a = (i as f64).to_radians();
                    [center.x + radius * a.cos(), center.y + radius * a.sin()]
                })
                .collect(),
            Boundary::Polygon(poly) => {
                let mut v: Vec<[f64; 2]> = poly.vertices.iter().map(|p| [p.x, p.y]).collect();
                v.push(v[0]);
                v
            }
        }
    }

    /// Signed distance of `p` to the outline: positive inside the object (mm).
    pub fn signed_distance_mm(&self, p: Point2<f64>) -> f64 {
        match &self.boundary {
            Boundary::HalfPlane { point, inward } => (p - point).dot(inward),
            Boundary::Disk { center, radius } => radius - (p - center).norm(),
            Boundary::Polygon(poly) => poly.project(p).1,
        }
    }

    /// True when `p` lies on the object's top face.
    pub fn contains(&self, p: Point2<f64>) -> bool {
        self.signed_distance_mm(p) >= 0.0
    }

    /// Nearest boundary point, signed distance, tangent angle and curvature for `p`.
    pub fn query(&self, p: Point2<f64>) -> BoundaryQuery {
        match &self.boundary {
            Boundary::HalfPlane { point, inward } => {
                let d = (p - point).dot(inward);
                BoundaryQuery {
                    nearest_mm: p - inward * d,
                    signed_distance_mm: d,
                    tangent_angle_deg: wrap_deg_360(inward.y.atan2(inward.x).to_degrees() - 90.0),
                    curvature_per_mm: 0.0,
                }
            }
            Boundary::Disk { center, radius } => {
                let v = p - center;
                let dir = if v.norm() > 1e-12 {
                    v / v.norm()
                } else {
                    Vector2::x()
                };
                BoundaryQuery {
                    nearest_mm: center + dir * *radius,
                    signed_distance_mm: radius - v.norm(),
                    tangent_angle_deg: wrap_deg_360(dir.y.atan2(dir.x).to_degrees() + 90.0),
                    curvature_per_mm: 1.0 / radius,
                }
            }
            Boundary::Polygon(poly) => poly.query(p),
        }
    }
}

fn check_extent(what: &str, extent: f64) -> Result<(), GeometryError> {
    if !(MIN_EXTENT_MM..=MAX_EXTENT_MM).contains(&extent) {
        return Err(invalid(
            what,
            format!(
                "size {extent:.4} mm is outside {MIN_EXTENT_MM}..{MAX_EXTENT_MM} mm — coordinates must be in millimetres"
            ),
        ));
    }
    Ok(())
}

fn bbox(pts: &[Point2<f64>]) -> (Point2<f64>, Point2<f64>) {
    let mut min = Point2::new(f64::INFINITY, f64::INFINITY);
    let mut max = Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
    for p in pts {
        min.x = min.x.min(p.x);
        min.y = min.y.min(p.y);
        max.x = max.x.max(p.x);
        max.y = max.y.max(p.y);
    }
    (min, max)
}

fn signed_area(v: &[Point2<f64>]) -> f64 {
    let n = v.len();
    (0..n)
        .map(|i| {
            let (a, b) = (v[i], v[(i + 1) % n]);
            a.x * b.y - b.x * a.y
        })
        .sum::<f64>()
        / 2.0
}

fn cross(a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

fn segments_intersect(p1: Point2<f64>, p2: Point2<f64>, q1: Point2<f64>, q2: Point2<f64>) -> bool {
    let d1 = cross(p2 - p1, q1 - p1);
    let d2 = cross(p2 - p1, q2 - p1);
    let d3 = cross(q2 - q1, p1 - q1);
    let d4 = cross(q2 - q1, p2 - q1);
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    let on = |a: Point2<f64>, b: Point2<f64>, c: Point2<f64>, d: f64| {
        d == 0.0
            && c.x >= a.x.min(b.x)
            && c.x <= a.x.max(b.x)
            && c.y >= a.y.min(b.y)
            && c.y <= a.y.max(b.y)
    };
    on(p1, p2, q1, d1) || on(p1, p2, q2, d2) || on(q1, q2, p1, d3) || on(q1, q2, p2, d4)
}

/// First pair of non-adjacent edges that touch or cross (sweep over x-sorted edge boxes).
fn find_self_intersection(v: &[Point2<f64>]) -> Option<(usize, usize)> {
    let n = v.len();
    let mut edges: Vec<(f64, f64, usize)> = (0..n)
        .map(|i| {
            let (a, b) = (v[i], v[(i + 1) % n]);
            (a.x.min(b.x), a.x.max(b.x), i)
        })
        .collect();
    edges.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (k, &(_, max_x, i)) in edges.iter().enumerate() {
        for &(min_x2, _, j) in &edges[k + 1..] {
            if min_x2 > max_x {
                break;
            }
            let adjacent = (i + 1) % n == j || (j + 1) % n == i;
            if adjacent {
                // Adjacent edges share a vertex; they only overlap if they fold back on each other.
                let (shared, a, b) = if (i + 1) % n == j {
                    (v[j], v[i], v[(j + 1) % n])
                } else {
                    (v[i], v[j], v[(i + 1) % n])
                };
                let (da, db) = (a - shared, b - shared);
                if cross(da, db).abs() < 1e-12 * da.norm() * db.norm() && da.dot(&db) > 0.0 {
                    return Some((i.min(j), i.max(j)));
                }
                continue;
            }
            if segments_intersect(v[i], v[(i + 1) % n], v[j], v[(j + 1) % n]) {
                return Some((i.min(j), i.max(j)));
            }
        }
    }
    None
}

/// Replaces every corner of a closed polygon by a circular fillet of the given radius
/// (0 keeps the corner). Fillets of adjacent corners must fit on their shared edge.
pub fn fillet_polygon(
    corners: &[Point2<f64>],
    radii_mm: &[f64],
) -> Result<Vec<Point2<f64>>, GeometryError> {
    let n = corners.len();
    if n < 3 || radii_mm.len() != n {
        return Err(invalid(
            "fillet",
            "needs ≥ 3 corners and one radius per corner",
        ));
    }
    let ccw = signed_area(corners) > 0.0;
    let mut tangent_lengths = vec![0.0; n];
    let mut out = Vec::new();
    for i in 0..n {
        let r = radii_mm[i];
        if !(r.is_finite() && r >= 0.0) {
            return Err(invalid(
                "fillet",
                format!("radius {i} must be ≥ 0, got {r}"),
            ));
        }
        let prev = corners[(i + n - 1) % n];
        let next = corners[(i + 1) % n];
        let a = (prev - corners[i]).normalize();
        let b = (next - corners[i]).normalize();
        let half = a.dot(&b).clamp(-1.0, 1.0).acos() / 2.0;
        tangent_lengths[i] = if r > 0.0 { r / half.tan() } else { 0.0 };
    }
    for i in 0..n {
        let j = (i + 1) % n;
        let edge = (corners[j] - corners[i]).norm();
        if tangent_lengths[i] + tangent_lengths[j] > edge + 1e-9 {
            return Err(invalid(
                "fillet",
                format!("fillets at corners {i} and {j} do not fit on their {edge:.2} mm edge"),
            ));
        }
    }
    for i in 0..n {
        let r = radii_mm[i];
        let v = corners[i];
        if r == 0.0 {
            out.push(v);
            continue;
        }
        let prev = corners[(i + n - 1) % n];
        let next = corners[(i + 1) % n];
        let a = (prev - v).normalize();
        let b = (next - v).normalize();
        let t = tangent_lengths[i];
        let start = v + a * t;
        let end = v + b * t;
        let bisector = (a + b).normalize();
        let center_dist = (r * r + t * t).sqrt();
        let center = v + bisector * center_dist;
        let a0 = (start - center).y.atan2((start - center).x);
        let a1 = (end - center).y.atan2((end - center).x);
        // Sweep the short way from start to end (the fillet arc is always < 180°).
        let mut sweep = a1 - a0;
        while sweep > PI {
            sweep -= 2.0 * PI;
        }
        while sweep < -PI {
            sweep += 2.0 * PI;
        }
        let _ = ccw;
        let steps = ((r * sweep.abs() / MAX_SEGMENT_MM).ceil() as usize).max(2);
        for k in 0..=steps {
            let ang = a0 + sweep * k as f64 / steps as f64;
            out.push(center + Vector2::new(ang.cos(), ang.sin()) * r);
        }
    }
    // Drop near-duplicates (where two fillets meet exactly).
    let mut cleaned: Vec<Point2<f64>> = Vec::with_capacity(out.len());
    for p in out {
        if cleaned
            .last()
            .is_none_or(|q: &Point2<f64>| (p - q).norm() > 1e-6)
        {
            cleaned.push(p);
        }
    }
    if cleaned.len() > 1 && (cleaned[0] - cleaned[cleaned.len() - 1]).norm() <= 1e-6 {
        cleaned.pop();
    }
    Ok(cleaned)
}

/// Control polygon of the tape dispenser (mm, CCW, before placement).
pub const TAPE_DISPENSER_VERTICES_MM: [[f64; 2]; 7] = [
    [-40.0, 0.0],  // rear foot
    [60.0, 0.0],   // front foot
    [75.0, 22.0],  // cutter nose
    [60.0, 20.0],  // notch under the nose (concave)
    [40.0, 48.0],  // sweep over the tape roll
    [0.0, 55.0],   // top rear
    [-40.0, 40.0], // rear shoulder
];
/// Fillet radius at each control vertex (mm).
pub const TAPE_DISPENSER_RADII_MM: [f64; 7] = [8.0, 4.0, 2.0, 3.0, 25.0, 20.0, 10.0];

impl PolygonBoundary {
    /// (segment index, signed distance, nearest point, parameter along segment in [0,1]).
    fn project(&self, p: Point2<f64>) -> (u32, f64, Point2<f64>, f64) {
        let pt = parry2d::math::Point::new(p.x as f32, p.y as f32);
        let (proj, (seg, _loc)) = self
            .polyline
            .project_local_point_assuming_solid_interior_ccw(pt);
        let n = self.vertices.len();
        let a = self.vertices[seg as usize];
        let b = self.vertices[(seg as usize + 1) % n];
        // Refine the projection in f64 on the winning segment.
        let ab = b - a;
        let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
        let q = a + ab * t;
        let d = (p - q).norm();
        (seg, if proj.is_inside { d } else { -d }, q, t)
    }

    fn query(&self, p: Point2<f64>) -> BoundaryQuery {
        let (seg, sd, q, t) = self.project(p);
        let n = self.vertices.len();
        let seg = seg as usize;
        let a = self.vertices[seg];
        let b = self.vertices[(seg + 1) % n];
        let tangent = if sd.abs() > 1e-9 && (t <= 1e-9 || t >= 1.0 - 1e-9) {
            // Nearest point is a vertex: the direction to the point defines the normal there.
            let out = if sd < 0.0 { p - q } else { q - p };
            Vector2::new(out.y, -out.x) * -1.0
        } else {
            b - a
        };
        let tangent_angle_deg = wrap_deg_360(tangent.y.atan2(tangent.x).to_degrees());
        let s = self.arc[seg] + t * (b - a).norm();
        BoundaryQuery {
            nearest_mm: q,
            signed_distance_mm: sd,
            tangent_angle_deg,
            curvature_per_mm: self.curvature_at(s),
        }
    }

    fn point_at(&self, s: f64) -> (Point2<f64>, Vector2<f64>) {
        let perimeter = self.arc[self.arc.len() - 1];
        let s = s.rem_euclid(perimeter);
        let n = self.vertices.len();
        let i = match self.arc.binary_search_by(|x| x.total_cmp(&s)) {
            Ok(i) => i.min(n - 1),
            Err(i) => i.saturating_sub(1).min(n - 1),
        };
        let a = self.vertices[i];
        let b = self.vertices[(i + 1) % n];
        (a, b - a)
    }

    /// Turning angle of the tangent over ±[`CURVATURE_WINDOW_MM`] divided by the arc length.
    fn curvature_at(&self, s: f64) -> f64 {
        let h = CURVATURE_WINDOW_MM;
        let (_, d0) = self.point_at(s - h);
        let (_, d1) = self.point_at(s + h);
        let turn = d0.x * d1.y - d0.y * d1.x;
        let dot = d0.dot(&d1);
        turn.atan2(dot) / (2.0 * h)
    }
}

/// An object description as found in JSON shape files (mm and degrees):
///
/// ```json
/// {"type": "polygon", "units": "mm", "vertices_mm": [[0,0],[50,0],[50,30],[0,30],[0,0]]}
/// {"type": "disk", "center_mm": [0, 0], "radius_mm": 20}
/// {"type": "ellipse", "center_mm": [0, 0], "semi_axes_mm": [40, 25], "rotation_deg": 30}
/// {"type": "rounded_rectangle", "center_mm": [0,0], "size_mm": [80, 40], "corner_radius_mm": 5}
/// {"type": "tape_dispenser", "center_mm": [0, 0], "rotation_deg": 0}
/// ```
/// A polygon must be closed: its last vertex repeats the first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ShapeSpec {
    Disk {
        #[serde(default)]
        center_mm: [f64; 2],
        radius_mm: f64,
    },
    Ellipse {
        #[serde(default)]
        center_mm: [f64; 2],
        semi_axes_mm: [f64; 2],
        #[serde(default)]
        rotation_deg: f64,
    },
    RoundedRectangle {
        #[serde(default)]
        center_mm: [f64; 2],
        size_mm: [f64; 2],
        #[serde(default)]
        corner_radius_mm: f64,
        #[serde(default)]
        rotation_deg: f64,
    },
    TapeDispenser {
        #[serde(default)]
        center_mm: [f64; 2],
        #[serde(default)]
        rotation_deg: f64,
    },
    Polygon {
        /// Must be "mm" (present so that a file in other units is refused, not misread).
        units: String,
        vertices_mm: Vec<[f64; 2]>,
    },
}

impl ShapeSpec {
    pub fn build(&self) -> Result<Object, GeometryError> {
        match self {
            ShapeSpec::Disk {
                center_mm,
                radius_mm,
            } => Object::disk(*center_mm, *radius_mm),
            ShapeSpec::Ellipse {
                center_mm,
                semi_axes_mm,
                rotation_deg,
            } => Object::ellipse(*center_mm, *semi_axes_mm, *rotation_deg),
            ShapeSpec::RoundedRectangle {
                center_mm,
                size_mm,
                corner_radius_mm,
                rotation_deg,
            } => Object::rounded_rectangle(*center_mm, *size_mm, *corner_radius_mm, *rotation_deg),
            ShapeSpec::TapeDispenser {
                center_mm,
                rotation_deg,
            } => Object::tape_dispenser(*center_mm, *rotation_deg),
            ShapeSpec::Polygon { units, vertices_mm } => {
                if units != "mm" {
                    return Err(invalid(
                        "polygon units",
                        format!(
                            "must be \"mm\", got {units:?} — convert the vertices to millimetres"
                        ),
                    ));
                }
                let n = vertices_mm.len();
                if n < 4 {
                    return Err(invalid(
                        "polygon vertices_mm",
                        format!("a closed polygon needs ≥ 3 vertices plus the first repeated at the end, got {n} points"),
                    ));
                }
                let (f, l) = (vertices_mm[0], vertices_mm[n - 1]);
                if (f[0] - l[0]).hypot(f[1] - l[1]) > 1e-6 {
                    return Err(invalid(
                        "polygon vertices_mm",
                        format!("is not closed: last vertex {l:?} differs from first {f:?} (repeat the first vertex at the end)"),
                    ));
                }
                Object::polygon(vertices_mm)
            }
        }
    }

    /// Parses a short command-line form, `disk:radius=50[,x=0,y=0]`,
    /// `ellipse:a=40,b=25[,rot=30]`, `rect:w=80,h=40[,r=5,rot=0]`, `tape[:rot=0]`, or else a
    /// path to a JSON shape file (returns `Ok(None)` for the path case so the caller reads it).
    pub fn parse_short(text: &str) -> Result<Option<ShapeSpec>, GeometryError> {
        let (kind, args) = match text.split_once(':') {
            Some((k, a)) => (k, a),
            None => (text, ""),
        };
        let mut kv = std::collections::HashMap::new();
        for part in args.split(',').filter(|s| !s.is_empty()) {
            let (k, v) = part
                .split_once('=')
                .ok_or_else(|| invalid(text, format!("expected key=value, got {part:?}")))?;
            let v: f64 = v
                .trim()
                .parse()
                .map_err(|_| invalid(text, format!("{k} = {v:?} is not a number")))?;
            kv.insert(k.trim().to_string(), v);
        }
        let get = |k: &str| kv.get(k).copied();
        let need = |k: &str| get(k).ok_or_else(|| invalid(text, format!("missing {k}=…")));
        let center = [get("x").unwrap_or(0.0), get("y").unwrap_or(0.0)];
        let spec = match kind {
            "disk" | "circle" => ShapeSpec::Disk {
                center_mm: center,
                radius_mm: need("radius").or_else(|_| need("r"))?,
            },
            "ellipse" => ShapeSpec::Ellipse {
                center_mm: center,
                semi_axes_mm: [need("a")?, need("b")?],
                rotation_deg: get("rot").unwrap_or(0.0),
            },
            "rect" | "rounded_rectangle" => ShapeSpec::RoundedRectangle {
                center_mm: center,
                size_mm: [need("w")?, need("h")?],
                corner_radius_mm: get("r").unwrap_or(0.0),
                rotation_deg: get("rot").unwrap_or(0.0),
            },
            "tape" | "tape_dispenser" => ShapeSpec::TapeDispenser {
                center_mm: center,
                rotation_deg: get("rot").unwrap_or(0.0),
            },
            _ => return Ok(None),
        };
        Ok(Some(spec))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn disk_queries_are_exact() {
        let d = Object::disk([10.0, 0.0], 20.0).unwrap();
        let q = d.query(Point2::new(35.0, 0.0));
        assert!((q.signed_distance_mm + 5.0).abs() < 1e-12);
        assert!((q.tangent_angle_deg - 90.0).abs() < 1e-9);
        assert!((q.curvature_per_mm - 0.05).abs() < 1e-12);
        assert!((q.nearest_mm - Point2::new(30.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn polygon_matches_square() {
        let sq = Object::polygon(&[[0.0, 0.0], [0.0, 40.0], [40.0, 40.0], [40.0, 0.0]]).unwrap(); // CW input
        let q = sq.query(Point2::new(20.0, 3.0));
        assert!((q.signed_distance_mm - 3.0).abs() < 1e-6);
        assert!(q.tangent_angle_deg.abs() < 1e-6); // bottom edge runs +x with the square on its left
        let q = sq.query(Point2::new(20.0, -2.0));
        assert!((q.signed_distance_mm + 2.0).abs() < 1e-6);
        // Corner: convex turn of 90° over a 2 mm window.
        let q = sq.query(Point2::new(41.0, 41.0));
        assert!((q.curvature_per_mm - (PI / 2.0) / 2.0).abs() < 1e-6);
        assert!((q.tangent_angle_deg - 135.0).abs() < 1e-6);
    }

    #[test]
    fn ellipse_and_rounded_rect_are_consistent() {
        let e = Object::ellipse([0.0, 0.0], [40.0, 20.0], 0.0).unwrap();
        let q = e.query(Point2::new(0.0, 25.0));
        assert!((q.signed_distance_mm + 5.0).abs() < 0.01);
        assert!((q.tangent_angle_deg - 180.0).abs() < 0.5);
        // Curvature at the end of the minor axis is b/a² = 20/1600.
        assert!((q.curvature_per_mm - 20.0 / 1600.0).abs() < 2e-3);
        let r = Object::rounded_rectangle([0.0, 0.0], [80.0, 40.0], 5.0, 0.0).unwrap();
        let q = r.query(Point2::new(45.0, 25.0));
        assert!((q.curvature_per_mm - 0.2).abs() < 0.03);
        assert!((r.signed_distance_mm(Point2::new(0.0, 0.0)) - 20.0).abs() < 1e-6);
    }

    #[test]
    fn tape_dispenser_has_small_radii() {
        let t = Object::tape_dispenser([0.0, 0.0], 0.0).unwrap();
        let outline = t.outline_mm();
        assert!(outline.len() > 100);
        // Somewhere on the outline the curvature reaches the 2 mm nose and a concave notch.
        let mut max_k: f64 = 0.0;
        let mut min_k: f64 = 0.0;
        for p in &outline {
            let q = t.query(Point2::new(p[0], p[1]));
            max_k = max_k.max(q.curvature_per_mm);
            min_k = min_k.min(q.curvature_per_mm);
        }
        assert!(max_k > 0.3, "max curvature {max_k}");
        assert!(min_k < -0.2, "min curvature {min_k}");
    }

    #[test]
    fn bad_polygons_are_refused() {
        let open = ShapeSpec::Polygon {
            units: "mm".into(),
            vertices_mm: vec![[0.0, 0.0], [40.0, 0.0], [40.0, 40.0], [0.0, 40.0]],
        };
        assert!(open.build().unwrap_err().to_string().contains("not closed"));
        let bowtie = ShapeSpec::Polygon {
            units: "mm".into(),
            vertices_mm: vec![
                [0.0, 0.0],
                [40.0, 0.0],
                [40.0, 40.0],
                [20.0, -10.0],
                [0.0, 40.0],
                [0.0, 0.0],
            ],
        };
        assert!(bowtie
            .build()
            .unwrap_err()
            .to_string()
            .contains("self-intersecting"));
        let metres = ShapeSpec::Polygon {
            units: "mm".into(),
            vertices_mm: vec![[0.0, 0.0], [0.04, 0.0], [0.04, 0.04], [0.0, 0.0]],
        };
        assert!(metres
            .build()
            .unwrap_err()
            .to_string()
            .contains("millimetres"));
        let units = ShapeSpec::Polygon {
            units: "m".into(),
            vertices_mm: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 0.0]],
        };
        assert!(units.build().is_err());
        assert!(Object::disk([0.0, 0.0], -1.0).is_err());
        assert!(Object::disk([0.0, 0.0], f64::NAN).is_err());
        assert!(Object::rounded_rectangle([0.0, 0.0], [10.0, 10.0], 6.0, 0.0).is_err());
        assert!(
            serde_json::from_str::<ShapeSpec>(r#"{"type":"disk","radius_mm":5,"colour":1}"#)
                .is_err()
        );
    }

    #[test]
    fn short_forms_parse() {
        let s = ShapeSpec::parse_short("disk:radius=50,x=1")
            .unwrap()
            .unwrap();
        assert_eq!(
            s,
            ShapeSpec::Disk {
                center_mm: [1.0, 0.0],
                radius_mm: 50.0
            }
        );
        assert!(ShapeSpec::parse_short("shapes/foo.json").unwrap().is_none());
        assert!(ShapeSpec::parse_short("disk:radius=abc").is_err());
        assert!(ShapeSpec::parse_short("disk:x=1").is_err());
    }

    proptest! {
        #[test]
        fn disk_polygon_agree(px in -60.0f64..60.0, py in -60.0f64..60.0) {
            let disk = Object::disk([0.0, 0.0], 30.0).unwrap();
            let poly = Object::ellipse([0.0, 0.0], [30.0, 30.0], 0.0).unwrap();
            let p = Point2::new(px, py);
            let (a, b) = (disk.query(p), poly.query(p));
            prop_assert!((a.signed_distance_mm - b.signed_distance_mm).abs() < 0.01);
            if (a.signed_distance_mm).abs() > 0.5 {
                prop_assert!(wrap_deg_180(a.tangent_angle_deg - b.tangent_angle_deg).abs() < 1.0);
            }
        }

        #[test]
        fn moving_along_inward_normal_increases_distance(px in -60.0f64..60.0, py in -60.0f64..60.0, step in 0.01f64..0.5) {
            let obj = Object::tape_dispenser([0.0, 0.0], 17.0).unwrap();
            let p = Point2::new(px, py);
            let q = obj.query(p);
            // Outside points only: moving inward by less than the distance stays on the same feature.
            prop_assume!(q.signed_distance_mm < -0.6);
            let n = rotate(Vector2::x(), q.tangent_angle_deg + 90.0);
            let d2 = obj.signed_distance_mm(p + n * step);
            prop_assert!((d2 - q.signed_distance_mm - step).abs() < 1e-3 * (1.0 + step) + 0.02);
        }
    }
}
