//! Cross-check of the kd-tree PlanePCA normals and curvature (eq. 8) against Open3D, point by
//! point, on the same cloud. Skips — printing why — when `python3` with `open3d` and `numpy` is
//! not available (`pip install open3d`).

use activetouch_vision::io::write_ply;
use activetouch_vision::normals::normals_of_points;
use std::process::Command;

const SCRIPT: &str = r#"
import sys
import numpy as np
import open3d as o3d
src, k, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
pcd = o3d.io.read_point_cloud(src)
param = o3d.geometry.KDTreeSearchParamKNN(knn=k)
pcd.estimate_normals(param)
pcd.orient_normals_towards_camera_location(np.zeros(3))
pcd.estimate_covariances(param)
cov = np.asarray(pcd.covariances)
lam = np.linalg.eigvalsh(cov)
curv = lam[:, 0] / lam.sum(axis=1)
res = np.hstack([np.asarray(pcd.points), np.asarray(pcd.normals), curv[:, None]])
np.savetxt(out, res, fmt="%.17g")
"#;

/// A wavy, noisy surface seen from the origin: z ≈ 1000 mm, features of a few mm (deterministic).
fn cloud() -> Vec<[f64; 3]> {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut noise = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut pts = Vec::new();
    for i in 0..60 {
        for j in 0..50 {
            let (x, y) = (
                i as f64 * 3.0 - 90.0 + noise(),
                j as f64 * 3.0 - 75.0 + noise(),
            );
            let z = 1000.0 + 0.2 * x + 8.0 * (x / 25.0).sin() * (y / 30.0).cos() + 0.5 * noise();
            pts.push([x, y, z]);
        }
    }
    pts
}

#[test]
fn kdtree_normals_and_curvature_match_open3d() {
    let probe = Command::new("python3")
        .args(["-c", "import open3d, numpy"])
        .output();
    match probe {
        Ok(o) if o.status.success() => {}
        Ok(o) => {
            eprintln!(
                "SKIPPED: python3 cannot import open3d/numpy ({}); `pip install open3d` to run this cross-check",
                String::from_utf8_lossy(&o.stderr).lines().last().unwrap_or("")
            );
            return;
        }
        Err(e) => {
            eprintln!("SKIPPED: python3 not available ({e})");
            return;
        }
    }
    let dir = std::env::temp_dir().join(format!("activetouch-o3d-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (ply, out) = (dir.join("cloud.ply"), dir.join("o3d.txt"));
    let pts = cloud();
    write_ply(&ply, &pts, None).unwrap();
    let k = 16;
    let run = Command::new("python3")
        .args([
            "-c",
            SCRIPT,
            ply.to_str().unwrap(),
            &k.to_string(),
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "open3d script failed: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let theirs: Vec<Vec<f64>> = text
        .lines()
        .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(theirs.len(), pts.len());
    let ours = normals_of_points(&pts, k, [0.0; 3]).unwrap();
    let (mut n_ok, mut c_ok, mut worst_dot, mut worst_dc) = (0, 0, 1.0f64, 0.0f64);
    for (i, row) in theirs.iter().enumerate() {
        assert!(
            (row[0] - pts[i][0]).abs() < 1e-9 && (row[2] - pts[i][2]).abs() < 1e-9,
            "point order"
        );
        let (n, c) = ours[i].expect("normal");
        let dot = n[0] * row[3] + n[1] * row[4] + n[2] * row[5];
        let dc = (c - row[6]).abs();
        worst_dot = worst_dot.min(dot);
        worst_dc = worst_dc.max(dc);
        n_ok += usize::from(dot > 1.0 - 1e-9);
        c_ok += usize::from(dc < 1e-9);
    }
    eprintln!(
        "open3d cross-check on {} points, k = {k}: {n_ok} normals and {c_ok} curvatures agree to 1e-9; \
         worst normal dot {worst_dot:.12}, worst curvature difference {worst_dc:.3e}",
        pts.len()
    );
    // Identical neighbourhoods give identical results; allow a few kNN ties to differ.
    assert!(
        n_ok as f64 >= 0.995 * pts.len() as f64,
        "{n_ok} normals agree"
    );
    assert!(
        c_ok as f64 >= 0.995 * pts.len() as f64,
        "{c_ok} curvatures agree"
    );
    assert!(worst_dot > 0.0, "a normal points away from the viewpoint");
}
