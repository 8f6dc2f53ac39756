//! `activetouch vision contour | render | normals`: the depth-camera pipeline from the command line.
//!
//! - `contour` runs a 16-bit depth PNG (mm) through PlanePCA normals, region growing and the
//!   perimeter, and writes the contour in the robot frame with normal/curvature statistics (JSON);
//! - `render` produces a simulated Kinect V2 frame of an extruded object (and the matching
//!   extrinsics file), so the pipeline can be tried without a camera;
//! - `normals` computes kd-tree PlanePCA normals of an unorganized PLY cloud (for cross-checks
//!   with other point-cloud libraries).

use std::path::{Path, PathBuf};

use super::bad_input;
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use serde::Serialize;

use activetouch_devices::{DepthCamera, DepthFrame};
use activetouch_sim::kinect::{
    CameraPose, ExtrudedObject, KinectNoise, SimKinect, DEFAULT_AZIMUTH_DEG, DEFAULT_DISTANCE_MM,
    DEFAULT_ELEVATION_DEG,
};
use activetouch_sim::{Object, ShapeSpec};
use activetouch_vision::io::{read_depth_png, read_ply_points, write_depth_png_u16, write_ply};
use activetouch_vision::nalgebra;
use activetouch_vision::normals::normals_of_points;
use activetouch_vision::pipeline::{
    extract_contour, pixel_of_robot_point, PipelineParams, PipelineStats,
};
use activetouch_vision::{
    Extrinsics, ExtrinsicsConfig, Intrinsics, NeighbourSearch, NormalParams, PixelRect,
    RegionParams, Seeds,
};

/// Depth-camera vision: contour extraction, simulated frames, normals.
#[derive(Args, Debug)]
pub struct VisionArgs {
    #[command(subcommand)]
    pub command: VisionCommand,
}

#[derive(Subcommand, Debug)]
pub enum VisionCommand {
    /// Depth PNG → object contour in the robot frame (PlanePCA, region growing, perimeter).
    Contour(ContourArgs),
    /// Render a simulated Kinect V2 depth frame of an extruded object on a table.
    Render(RenderArgs),
    /// Capture one depth frame from a camera (a Kinect V2 with `--features kinect2`, or the
    /// simulated one) → 16-bit depth PNG, and the camera's own intrinsics for `--intrinsics`.
    Capture(CaptureArgs),
    /// kd-tree PlanePCA normals and curvature of a PLY point cloud → PLY with nx ny nz curvature.
    Normals(NormalsArgs),
}

/// Arguments of `vision contour`.
#[derive(Args, Debug)]
pub struct ContourArgs {
    /// 16-bit grayscale PNG, depth in mm, 0 = invalid.
    pub depth: PathBuf,
    /// `kinect2` or a TOML/JSON file with width, height, fx, fy, cx, cy (pixels).
    #[arg(long, default_value = "kinect2")]
    pub intrinsics: String,
    /// Camera-to-robot extrinsics TOML (see fixtures/vision/cam.toml); identity if omitted.
    #[arg(long)]
    pub extrinsics: Option<PathBuf>,
    /// Seed pixel(s) `u,v` for region growing (repeatable); otherwise automatic.
    #[arg(long = "seed-px", value_name = "U,V")]
    pub seed_px: Vec<String>,
    /// Region of interest `u0,v0,u1,v1` for the automatic seed (default: central quarter).
    #[arg(long, value_name = "U0,V0,U1,V1")]
    pub roi: Option<String>,
    /// Robot-frame point `x,y,z` (mm) on the object's top to seed region growing at (projected
    /// into the image).
    #[arg(long = "seed-mm", value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub seed_mm: Option<String>,
    /// Neighbourhood of the PlanePCA normals: `wknn` (k nearest in 3D among the image window),
    /// `window` (the whole window, integral images), `kdtree` (exact k nearest in 3D).
    #[arg(long, default_value = "window")]
    pub search: String,
    /// Half-width h of the (2h+1)² image window.
    #[arg(long, default_value_t = 2)]
    pub window: usize,
    /// k of the k-nearest-neighbour searches.
    #[arg(long, default_value_t = 16)]
    pub k: usize,
    /// d0 of Algorithm 1: maximum neighbour distance in percent of the range (paper 0.5).
    #[arg(long, default_value_t = 0.5)]
    pub d0_percent: f64,
    /// λ0 of Algorithm 1: maximum curvature λ₀/(λ₀+λ₁+λ₂).
    #[arg(long, default_value_t = 0.1)]
    pub curvature_max: f64,
    /// ϑ0 of Algorithm 1: maximum angle between neighbouring normals, degrees.
    #[arg(long, default_value_t = 8.0)]
    pub angle_max_deg: f64,
    /// Known true outline (`disk:radius=50` or a shape JSON) to report how far inside it the
    /// contour lies.
    #[arg(long)]
    pub truth: Option<String>,
    /// Also write the organized cloud with normals and curvature (robot frame) as PLY.
    #[arg(long)]
    pub cloud_out: Option<PathBuf>,
    /// Output JSON.
    #[arg(long)]
    pub out: PathBuf,
}

/// Arguments of `vision render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// `disk:radius=50[,x=..,y=..]`, `ellipse:a=..,b=..`, `rect:w=..,h=..[,r=..]`, `tape`, or a
    /// shape JSON file (mm).
    #[arg(long)]
    pub object: String,
    /// Height of the extruded object above the table, mm.
    #[arg(long, default_value_t = DEFAULT_THICKNESS_MM)]
    pub thickness_mm: f64,
    /// Camera distance from the object's centre, mm.
    #[arg(long, default_value_t = DEFAULT_DISTANCE_MM)]
    pub distance_mm: f64,
    /// Camera elevation above the table, degrees.
    #[arg(long, default_value_t = DEFAULT_ELEVATION_DEG)]
    pub elevation_deg: f64,
    /// Camera azimuth around the object, degrees (−90 = on the −y side).
    #[arg(long, default_value_t = DEFAULT_AZIMUTH_DEG, allow_hyphen_values = true)]
    pub azimuth_deg: f64,
    /// Place the camera by an extrinsics TOML instead of distance/elevation/azimuth.
    #[arg(long)]
    pub extrinsics: Option<PathBuf>,
    /// Noise-free frame (no axial noise, mixing, dropouts).
    #[arg(long)]
    pub ideal: bool,
    /// Seed of the camera's noise stream.
    #[arg(long, default_value_t = DEFAULT_CAMERA_SEED)]
    pub seed: u64,
    /// Number of the frame in the camera's stream (0 = first capture).
    #[arg(long, default_value_t = 0)]
    pub frame: usize,
    /// Write the camera extrinsics used (TOML) here, for `vision contour --extrinsics`.
    #[arg(long)]
    pub write_extrinsics: Option<PathBuf>,
    /// Output 16-bit depth PNG (mm).
    #[arg(long)]
    pub out: PathBuf,
}

/// Default `vision render --thickness-mm`.
const DEFAULT_THICKNESS_MM: f64 = 10.0;
/// Default `vision render --seed`.
const DEFAULT_CAMERA_SEED: u64 = 1;

impl RenderArgs {
    /// `vision render --object OBJECT` with every other option at its default (no output file).
    fn default_view(object: &str) -> Self {
        Self {
            object: object.to_string(),
            thickness_mm: DEFAULT_THICKNESS_MM,
            distance_mm: DEFAULT_DISTANCE_MM,
            elevation_deg: DEFAULT_ELEVATION_DEG,
            azimuth_deg: DEFAULT_AZIMUTH_DEG,
            extrinsics: None,
            ideal: false,
            seed: DEFAULT_CAMERA_SEED,
            frame: 0,
            write_extrinsics: None,
            out: PathBuf::new(),
        }
    }
}

/// Arguments of `vision capture`.
#[derive(Args, Debug)]
pub struct CaptureArgs {
    /// `kinect2` (the first Kinect V2 found) or `kinect2:SERIAL` — both need a build with
    /// `--features kinect2` — or `sim`: the simulated Kinect V2 looking at `--object`.
    #[arg(long, default_value = "kinect2")]
    pub camera: String,
    /// With `--camera sim`: the object on the table (as for `vision render`).
    #[arg(long, default_value = "disk:radius=50")]
    pub object: String,
    /// Frames captured and dropped before the one kept (a Kinect's first frames after it is
    /// opened can be incomplete).
    #[arg(long, default_value_t = 0)]
    pub skip: usize,
    /// Write the camera's intrinsics (TOML: width, height, fx, fy, cx, cy) here, for
    /// `vision contour --intrinsics` and `follow --intrinsics`.
    #[arg(long)]
    pub write_intrinsics: Option<PathBuf>,
    /// Output 16-bit depth PNG (mm, 0 = invalid).
    #[arg(long)]
    pub out: PathBuf,
}

/// Arguments of `vision normals`.
#[derive(Args, Debug)]
pub struct NormalsArgs {
    /// PLY point cloud (ascii or binary little-endian), mm.
    pub cloud: PathBuf,
    /// Number of nearest neighbours (query point included).
    #[arg(long, default_value_t = 16)]
    pub k: usize,
    /// Viewpoint the normals are turned towards `x,y,z` (mm).
    #[arg(long, default_value = "0,0,0", allow_hyphen_values = true)]
    pub viewpoint_mm: String,
    /// Output binary PLY with x y z nx ny nz curvature.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: &VisionArgs) -> Result<()> {
    match &args.command {
        VisionCommand::Contour(a) => contour(a),
        VisionCommand::Render(a) => render(a),
        VisionCommand::Capture(a) => capture(a),
        VisionCommand::Normals(a) => normals(a),
    }
}

fn parse_list<const N: usize>(text: &str, what: &str) -> Result<[f64; N]> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != N {
        bad_input!("{what}: expected {N} comma-separated numbers, got {text:?}");
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p
            .parse()
            .with_context(|| format!("{what}: {p:?} is not a number"))?;
    }
    Ok(out)
}

fn parse_pixel(text: &str, what: &str) -> Result<(usize, usize)> {
    let [u, v] = parse_list::<2>(text, what)?;
    if u < 0.0 || v < 0.0 || u.fract() != 0.0 || v.fract() != 0.0 {
        bad_input!("{what}: pixel coordinates must be non-negative integers, got {text:?}");
    }
    Ok((u as usize, v as usize))
}

pub(crate) fn load_intrinsics(spec: &str) -> Result<Intrinsics> {
    if spec == "kinect2" {
        return Ok(Intrinsics::kinect2());
    }
    let path = Path::new(spec);
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("--intrinsics {spec:?}: not `kinect2` and not a readable file"))?;
    let k: Intrinsics = if spec.ends_with(".json") {
        serde_json::from_str(&text).with_context(|| format!("{spec}: bad intrinsics JSON"))?
    } else {
        toml::from_str(&text).with_context(|| format!("{spec}: bad intrinsics TOML"))?
    };
    k.validate().with_context(|| spec.to_string())?;
    Ok(k)
}

fn load_extrinsics_config(path: &Path) -> Result<ExtrinsicsConfig> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read extrinsics {}", path.display()))?;
    toml::from_str(&text).with_context(|| format!("{}: bad extrinsics TOML", path.display()))
}

pub(crate) fn load_extrinsics(path: &Path) -> Result<Extrinsics> {
    load_extrinsics_config(path)?
        .to_extrinsics()
        .with_context(|| format!("{}", path.display()))
}

fn load_object(spec: &str) -> Result<Object> {
    let obj = match ShapeSpec::parse_short(spec).with_context(|| format!("object {spec:?}"))? {
        Some(s) => s.build(),
        None => Object::from_json_file(Path::new(spec)),
    };
    obj.with_context(|| format!("object {spec:?}"))
}

#[derive(Serialize)]
struct TruthStats {
    /// Signed distance of contour points from the true outline, mm, positive = inside the object.
    mean_inside_mm: f64,
    median_inside_mm: f64,
    min_inside_mm: f64,
    max_inside_mm: f64,
    /// Share of contour points inside the true outline.
    fraction_inside: f64,
}

#[derive(Serialize)]
struct ContourReport {
    units: &'static str,
    frame: &'static str,
    orientation: &'static str,
    depth_file: String,
    intrinsics: Intrinsics,
    extrinsics: ExtrinsicsConfig,
    normals: NormalParams,
    region: RegionParams,
    stats: PipelineStats,
    #[serde(skip_serializing_if = "Option::is_none")]
    truth: Option<TruthStats>,
    contour_robot_mm: Vec<[f64; 3]>,
    contour_camera_mm: Vec<[f64; 3]>,
    contour_pixels: Vec<(usize, usize)>,
}

fn contour(a: &ContourArgs) -> Result<()> {
    let mut inputs = vec![("the depth frame", a.depth.as_path())];
    if let Some(extrinsics) = &a.extrinsics {
        inputs.push(("--extrinsics", extrinsics.as_path()));
    }
    super::refuse_same_path("--out", &a.out, &inputs)?;
    if let Some(cloud) = &a.cloud_out {
        super::refuse_same_path("--cloud-out", cloud, &inputs)?;
        super::warn_on_extension("--cloud-out", cloud, &["ply"], "PLY");
    }
    super::warn_on_extension("--out", &a.out, &["json"], "JSON");
    let depth = read_depth_png(&a.depth)?;
    let intrinsics = load_intrinsics(&a.intrinsics)?;
    let extrinsics = match &a.extrinsics {
        Some(p) => load_extrinsics(p)?,
        None => Extrinsics::identity(),
    };
    let seeds = contour_seeds(a, &intrinsics, &extrinsics)?;
    let (normals, region) = contour_params(a)?;
    let params = PipelineParams {
        normals,
        region,
        seeds,
    };
    let out = extract_contour(&depth, &intrinsics, &extrinsics, &params)
        .with_context(|| format!("vision pipeline on {}", a.depth.display()))?;

    let truth = match &a.truth {
        Some(spec) => Some(truth_stats(&load_object(spec)?, &out.contour.robot_mm)),
        None => None,
    };
    if let Some(p) = &a.cloud_out {
        write_robot_cloud(p, &out, &extrinsics)?;
    }
    let report = ContourReport {
        units: "mm",
        frame: "robot (p_robot = R p_cam + t)",
        orientation: "counter-clockwise in the robot xy plane",
        depth_file: a.depth.display().to_string(),
        intrinsics,
        extrinsics: ExtrinsicsConfig::from_extrinsics(&extrinsics),
        normals,
        region,
        stats: out.stats.clone(),
        truth,
        contour_robot_mm: out.contour.robot_mm.clone(),
        contour_camera_mm: out.contour.camera_mm.clone(),
        contour_pixels: out.contour.pixels.clone(),
    };
    let json = serde_json::to_string_pretty(&report)?;
    super::write_output(&a.out, json)?;
    let s = &out.stats;
    eprintln!(
        "contour: {} points, region {} px, centroid ({:.1}, {:.1}, {:.1}) mm, mean radius {:.1} mm{}",
        s.contour_points,
        s.region_pixels,
        s.contour_centroid_mm[0],
        s.contour_centroid_mm[1],
        s.contour_centroid_mm[2],
        s.contour_mean_radius_mm,
        report
            .truth
            .as_ref()
            .map(|t| format!(", {:.2} mm inside the true outline (mean)", t.mean_inside_mm))
            .unwrap_or_default()
    );
    Ok(())
}

/// The region-growing seeds of `vision contour`: `--seed-mm` (a robot point projected into
/// the image), `--seed-px`, or automatic ones inside `--roi` (default: the central quarter).
fn contour_seeds(
    a: &ContourArgs,
    intrinsics: &Intrinsics,
    extrinsics: &Extrinsics,
) -> Result<Seeds> {
    Ok(if let Some(text) = &a.seed_mm {
        if !a.seed_px.is_empty() {
            bad_input!("give --seed-mm or --seed-px, not both");
        }
        let p = parse_list::<3>(text, "--seed-mm")?;
        let px = pixel_of_robot_point(intrinsics, extrinsics, p).with_context(|| {
            format!("--seed-mm {text}: the point does not project into the image")
        })?;
        Seeds::Pixels(vec![px])
    } else if !a.seed_px.is_empty() {
        Seeds::Pixels(
            a.seed_px
                .iter()
                .map(|s| parse_pixel(s, "--seed-px"))
                .collect::<Result<_>>()?,
        )
    } else {
        let roi = match &a.roi {
            Some(text) => {
                let [u0, v0, u1, v1] = parse_list::<4>(text, "--roi")?;
                if [u0, v0, u1, v1]
                    .iter()
                    .any(|x| *x < 0.0 || x.fract() != 0.0)
                {
                    bad_input!("--roi: pixel bounds must be non-negative integers, got {text:?}");
                }
                PixelRect {
                    u0: u0 as usize,
                    v0: v0 as usize,
                    u1: u1 as usize,
                    v1: v1 as usize,
                }
            }
            None => PixelRect::central(intrinsics.width, intrinsics.height, 0.25),
        };
        Seeds::Auto { roi: Some(roi) }
    })
}

/// The normal-estimation and region-growing parameters of `vision contour`.
fn contour_params(a: &ContourArgs) -> Result<(NormalParams, RegionParams)> {
    let normals = NormalParams {
        search: match a.search.as_str() {
            "wknn" => NeighbourSearch::WindowKnn {
                half_width: a.window,
                k: a.k,
            },
            "window" => NeighbourSearch::Window {
                half_width: a.window,
            },
            "kdtree" => NeighbourSearch::KdTree { k: a.k },
            other => bad_input!("--search {other:?}: expected wknn, window or kdtree"),
        },
        ..NormalParams::default()
    };
    let region = RegionParams {
        d0_percent_of_range: a.d0_percent,
        curvature_max: a.curvature_max,
        normal_angle_max_deg: a.angle_max_deg,
        ..RegionParams::default()
    };
    Ok((normals, region))
}

/// Writes the cloud and its normals, in the robot frame, as PLY.
fn write_robot_cloud(
    path: &std::path::Path,
    out: &activetouch_vision::PipelineOutput,
    extrinsics: &Extrinsics,
) -> Result<()> {
    let robot = out.cloud.transformed(extrinsics);
    let normals_robot: Vec<[f64; 3]> = out
        .normals
        .normals
        .iter()
        .map(|n| (extrinsics.rotation * nalgebra::Vector3::from(*n)).into())
        .collect();
    write_ply(
        path,
        robot.points(),
        Some((&normals_robot, &out.normals.curvature)),
    )?;
    Ok(())
}

fn truth_stats(object: &Object, contour: &[[f64; 3]]) -> TruthStats {
    let mut d: Vec<f64> = contour
        .iter()
        .map(|p| object.signed_distance_mm(nalgebra::Point2::new(p[0], p[1])))
        .collect();
    d.sort_by(f64::total_cmp);
    let n = d.len().max(1);
    TruthStats {
        mean_inside_mm: d.iter().sum::<f64>() / n as f64,
        median_inside_mm: d.get(d.len() / 2).copied().unwrap_or(f64::NAN),
        min_inside_mm: d.first().copied().unwrap_or(f64::NAN),
        max_inside_mm: d.last().copied().unwrap_or(f64::NAN),
        fraction_inside: d.iter().filter(|x| **x > 0.0).count() as f64 / n as f64,
    }
}

/// Builds the simulated camera `render` would use (shared with the tests).
fn sim_camera(a: &RenderArgs) -> Result<(SimKinect, Extrinsics)> {
    let object = load_object(&a.object)?;
    let extruded = ExtrudedObject::new(object.outline_mm(), a.thickness_mm)
        .with_context(|| format!("object {:?}", a.object))?;
    let noise = if a.ideal {
        KinectNoise::ideal()
    } else {
        KinectNoise::default()
    };
    let cam = match &a.extrinsics {
        Some(p) => {
            let e = load_extrinsics(p)?;
            let pose = CameraPose {
                rotation: *e.rotation.matrix(),
                eye_mm: e.translation_mm,
            };
            SimKinect::new(pose, extruded, 0.0, noise, a.seed)?
        }
        None => {
            let (lo, hi) = extruded.bounds_mm();
            let target = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), a.thickness_mm];
            let pose = CameraPose::orbit(target, a.distance_mm, a.elevation_deg, a.azimuth_deg)?;
            SimKinect::new(pose, extruded, 0.0, noise, a.seed)?
        }
    };
    let pose = cam.pose();
    let extrinsics = Extrinsics {
        rotation: nalgebra::Rotation3::from_matrix_unchecked(pose.rotation),
        translation_mm: pose.eye_mm,
    };
    Ok((cam, extrinsics))
}

fn render(a: &RenderArgs) -> Result<()> {
    let mut inputs = vec![("--object", Path::new(&a.object))];
    if let Some(extrinsics) = &a.extrinsics {
        inputs.push(("--extrinsics", extrinsics.as_path()));
    }
    super::refuse_same_path("--out", &a.out, &inputs)?;
    if let Some(p) = &a.write_extrinsics {
        super::refuse_same_path("--write-extrinsics", p, &inputs)?;
        super::refuse_same_path("--write-extrinsics", p, &[("--out", &a.out)])?;
    }
    super::warn_on_extension("--out", &a.out, &["png"], "a 16-bit PNG");
    let (mut cam, extrinsics) = sim_camera(a)?;
    let (frame, _) = capture_frame(&mut cam, a.frame)?;
    let valid = write_frame(&a.out, &frame)?;
    if let Some(p) = &a.write_extrinsics {
        let mut cfg = ExtrinsicsConfig::from_extrinsics(&extrinsics);
        // Print 0 rather than rounding noise such as 6e-17.
        let tidy = |x: f64| if x.abs() < 1e-12 { 0.0 } else { x };
        cfg.translation_mm = cfg.translation_mm.map(tidy);
        cfg.rotation = cfg.rotation.map(|r| r.map(|row| row.map(tidy)));
        let header = "# Camera-to-robot extrinsics written by `activetouch vision render`.\n\
                      # p_robot = R * p_cam + t; camera frame x right, y down, z forward; mm.";
        write_toml(p, header, &cfg)?;
    }
    eprintln!(
        "rendered {}x{} depth frame ({} valid pixels) to {}",
        frame.width,
        frame.height,
        valid,
        a.out.display()
    );
    Ok(())
}

/// Whether `spec` names a live camera for [`open_camera`] (`kinect2` or `kinect2:…`) rather than
/// a file: a recording named `kinect2_….png` stays a file.
pub(crate) fn is_live_camera(spec: &str) -> bool {
    spec == "kinect2" || spec.starts_with("kinect2:")
}

/// Opens the camera `spec` names: `kinect2[:SERIAL]` (a build with `--features kinect2`), or
/// `sim` (the simulated Kinect V2 looking at `sim_object` from the default viewpoint).
pub(crate) fn open_camera(spec: &str, sim_object: &str) -> Result<Box<dyn DepthCamera>> {
    if spec == "sim" {
        return Ok(Box::new(
            sim_camera(&RenderArgs::default_view(sim_object))?.0,
        ));
    }
    let serial = match spec.strip_prefix("kinect2") {
        Some("") => None,
        Some(rest) if rest.len() > 1 && rest.starts_with(':') => Some(&rest[1..]),
        _ => bad_input!("camera {spec:?}: expected `kinect2`, `kinect2:SERIAL` or `sim`"),
    };
    open_kinect2(serial).with_context(|| format!("camera {spec:?}"))
}

#[cfg(feature = "kinect2")]
fn open_kinect2(serial: Option<&str>) -> Result<Box<dyn DepthCamera>> {
    Ok(Box::new(activetouch_hal::kinect2::Kinect2::open(serial)?))
}

#[cfg(not(feature = "kinect2"))]
fn open_kinect2(_serial: Option<&str>) -> Result<Box<dyn DepthCamera>> {
    anyhow::bail!(
        "this activetouch was built without Kinect V2 support: rebuild with `--features kinect2` \
         (needs libfreenect2, see docs/hardware.md), or record frames as 16-bit depth PNGs"
    )
}

/// The camera's intrinsics as the vision pipeline takes them (checked).
pub(crate) fn camera_intrinsics(camera: &dyn DepthCamera) -> Result<Intrinsics> {
    let c = camera.intrinsics();
    let k = Intrinsics {
        width: c.width as usize,
        height: c.height as usize,
        fx: c.fx,
        fy: c.fy,
        cx: c.cx,
        cy: c.cy,
    };
    k.validate()
        .with_context(|| format!("{}: the camera reports unusable intrinsics", camera.name()))?;
    Ok(k)
}

/// One frame from `camera` after dropping `skip`, checked against the camera's intrinsics,
/// with those intrinsics.
pub(crate) fn capture_frame(
    camera: &mut dyn DepthCamera,
    skip: usize,
) -> Result<(DepthFrame, Intrinsics)> {
    let k = camera_intrinsics(camera)?;
    let mut frame = camera
        .capture()
        .with_context(|| camera.name().to_string())?;
    for _ in 0..skip {
        frame = camera
            .capture()
            .with_context(|| camera.name().to_string())?;
    }
    let (w, h) = (frame.width as usize, frame.height as usize);
    if (w, h) != (k.width, k.height) || frame.depth_mm.len() != w * h {
        bad_input!(
            "{}: a {w}x{h} frame of {} pixels, but the camera's intrinsics are for {}x{}",
            camera.name(),
            frame.depth_mm.len(),
            k.width,
            k.height
        );
    }
    Ok((frame, k))
}

/// Writes `value` as TOML under the comment lines `header`.
fn write_toml(path: &Path, header: &str, value: &impl Serialize) -> Result<()> {
    let text = format!("{header}\n{}", toml::to_string(value)?);
    super::write_output(path, text)
}

/// Writes `frame` as a 16-bit depth PNG; returns how many of its pixels are valid.
fn write_frame(path: &Path, frame: &DepthFrame) -> Result<usize> {
    write_depth_png_u16(
        path,
        frame.width as usize,
        frame.height as usize,
        &frame.depth_mm,
    )?;
    Ok(frame.depth_mm.iter().filter(|&&d| d > 0).count())
}

fn capture(a: &CaptureArgs) -> Result<()> {
    let mut camera = open_camera(&a.camera, &a.object)?;
    let (frame, k) = capture_frame(camera.as_mut(), a.skip)?;
    let valid = write_frame(&a.out, &frame)?;
    if let Some(p) = &a.write_intrinsics {
        let header = format!(
            "# Intrinsics of {} written by `activetouch vision capture` (pixels).",
            camera.name()
        );
        write_toml(p, &header, &k)?;
    }
    eprintln!(
        "captured a {}x{} depth frame from {} ({valid} valid pixels) to {}",
        frame.width,
        frame.height,
        camera.name(),
        a.out.display()
    );
    Ok(())
}

fn normals(a: &NormalsArgs) -> Result<()> {
    super::refuse_same_path("--out", &a.out, &[("the cloud", &a.cloud)])?;
    super::warn_on_extension("--out", &a.out, &["ply"], "PLY");
    let points = read_ply_points(&a.cloud)?;
    let viewpoint = parse_list::<3>(&a.viewpoint_mm, "--viewpoint-mm")?;
    let res = normals_of_points(&points, a.k, viewpoint)
        .with_context(|| format!("normals of {}", a.cloud.display()))?;
    let normals: Vec<[f64; 3]> = res
        .iter()
        .map(|r| r.map(|x| x.0).unwrap_or([f64::NAN; 3]))
        .collect();
    let curv: Vec<f64> = res
        .iter()
        .map(|r| r.map(|x| x.1).unwrap_or(f64::NAN))
        .collect();
    write_ply(&a.out, &points, Some((&normals, &curv)))?;
    eprintln!(
        "{} points, k = {}, written to {}",
        points.len(),
        a.k,
        a.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use activetouch_devices::{CameraIntrinsics, DeviceError};

    /// A camera whose frames are `frame_size` whatever its intrinsics say, counting captures;
    /// the `fail_at`-th capture fails.
    struct StandIn {
        frame_size: (u32, u32),
        intrinsics: CameraIntrinsics,
        captures: usize,
        fail_at: Option<usize>,
    }

    impl DepthCamera for StandIn {
        fn name(&self) -> &str {
            "stand-in"
        }
        fn intrinsics(&self) -> CameraIntrinsics {
            self.intrinsics
        }
        fn capture(&mut self) -> std::result::Result<DepthFrame, DeviceError> {
            self.captures += 1;
            if self.fail_at == Some(self.captures) {
                return Err(DeviceError::Timeout {
                    device: "stand-in".into(),
                    command: "capture".into(),
                    timeout: std::time::Duration::from_millis(2000),
                });
            }
            let (width, height) = self.frame_size;
            let depth_mm = vec![self.captures as u16; (width * height) as usize];
            Ok(DepthFrame {
                width,
                height,
                depth_mm,
            })
        }
    }

    fn stand_in(frame_size: (u32, u32)) -> StandIn {
        StandIn {
            frame_size,
            intrinsics: CameraIntrinsics::kinect2(),
            captures: 0,
            fail_at: None,
        }
    }

    #[test]
    fn capture_keeps_the_frame_after_the_skipped_ones_with_the_cameras_intrinsics() {
        let mut cam = stand_in((512, 424));
        let (frame, k) = capture_frame(&mut cam, 3).unwrap();
        assert_eq!(cam.captures, 4);
        assert!(frame.depth_mm.iter().all(|&z| z == 4));
        assert_eq!(k, Intrinsics::kinect2());
    }

    #[test]
    fn capture_refuses_frames_and_intrinsics_that_do_not_fit() {
        let err = format!(
            "{:#}",
            capture_frame(&mut stand_in((640, 480)), 0).unwrap_err()
        );
        assert!(err.contains("640x480") && err.contains("512x424"), "{err}");
        let mut cam = stand_in((512, 424));
        cam.intrinsics.fx = 0.0;
        let err = format!("{:#}", capture_frame(&mut cam, 0).unwrap_err());
        assert!(
            err.contains("stand-in") && err.contains("intrinsics"),
            "{err}"
        );
        let mut cam = stand_in((512, 424));
        cam.fail_at = Some(2);
        let err = format!("{:#}", capture_frame(&mut cam, 5).unwrap_err());
        assert!(err.contains("stand-in"), "{err}");
        assert_eq!(cam.captures, 2, "a failed capture stops the capture");
    }

    /// The default camera setup with a 50 mm disk: the visual contour closes and lies inside the
    /// true outline — the bias the paper reports (Fig. 9A) emerging from the physics, with no
    /// offset added anywhere.
    #[test]
    fn default_disk_contour_lies_inside_the_true_outline() {
        let dir =
            std::env::temp_dir().join(format!("activetouch-cli-vision-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (png, cam_toml, json) = (dir.join("d.png"), dir.join("cam.toml"), dir.join("c.json"));
        let r = RenderArgs {
            seed: 7,
            write_extrinsics: Some(cam_toml.clone()),
            out: png.clone(),
            ..RenderArgs::default_view("disk:radius=50")
        };
        render(&r).unwrap();
        let c = ContourArgs {
            depth: png,
            intrinsics: "kinect2".into(),
            extrinsics: Some(cam_toml),
            seed_px: vec![],
            seed_mm: None,
            roi: None,
            search: "window".into(),
            window: 2,
            k: 16,
            d0_percent: 0.5,
            curvature_max: 0.1,
            angle_max_deg: 8.0,
            truth: Some("disk:radius=50".into()),
            cloud_out: None,
            out: json.clone(),
        };
        contour(&c).unwrap();
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let inside = v["truth"]["mean_inside_mm"].as_f64().unwrap();
        let frac = v["truth"]["fraction_inside"].as_f64().unwrap();
        let centre = &v["stats"]["contour_centroid_mm"];
        eprintln!("mean inside {inside} mm, fraction inside {frac}, centroid {centre}");
        assert!(inside > 1.0 && inside < 15.0, "mean inside {inside}");
        assert!(frac > 0.8, "fraction inside {frac}");
        // The top surface is level in the robot frame.
        assert!(v["stats"]["region_tilt_deg"].as_f64().unwrap() < 3.0);
    }

    #[test]
    fn bad_inputs_give_errors() {
        assert!(load_intrinsics("no-such-file.toml").is_err());
        assert!(parse_pixel("1,-2", "x").is_err());
        assert!(parse_list::<4>("1,2,3", "x").is_err());
        assert!(load_object("disk:radius=-3").is_err());
    }
}
