//! The TacTip membrane: how an indentation of the hemispherical pad moves the pins.
//!
//! The pad (radius `R`) is rasterised into cells on its projected (camera) plane in the sensor
//! frame. A contact gives an indentation depth `I(c)` per cell (mm). Each pin's x/y displacement
//! is (docs/simulation.md):
//! 1. **shear**: `k_s · (−∇(G_σ * I))(pin)`, the gradient of the indentation smoothed by an
//!    elastic Gaussian kernel of width σ — markers move tangentially away from where the gel is
//!    compressed; and
//! 2. **bulge**: the incompressible gel displaced by the contact (volume `V = Σ I·ΔA`) bulges the
//!    free membrane, pushing pins radially away from the contact centroid with a profile peaking
//!    `bulge_length_mm` from it, proportional to `V / V_ref`.
//!
//! Both are linear in `I`, so the shear term is a fixed sparse matrix (cell → pins) built once.

/// Elastic constants of a membrane (see module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MembraneParams {
    /// Pad radius (mm).
    pub pad_radius_mm: f64,
    /// Cell size of the indentation raster (mm).
    pub cell_mm: f64,
    /// Elastic smoothing width σ (mm).
    pub shear_sigma_mm: f64,
    /// Shear gain (dimensionless: mm of pin motion per unit indentation gradient).
    pub shear_gain: f64,
    /// Peak bulge displacement (mm) for the reference volume.
    pub bulge_gain_mm: f64,
    /// Distance from the contact centroid at which the bulge peaks (mm).
    pub bulge_length_mm: f64,
    /// Reference displaced volume (mm³): a flat press of ~3 mm.
    pub reference_volume_mm3: f64,
}

/// A pin lattice on a pad with the precomputed cell → pin shear matrix.
#[derive(Debug, Clone)]
pub struct Membrane {
    params: MembraneParams,
    /// Rest positions of the pins in the projected plane, sensor frame (mm).
    pins: Vec<[f64; 2]>,
    /// Cell centres (mm, sensor frame) and the pad's sag there (mm above its apex).
    cells: Vec<[f64; 2]>,
    sag: Vec<f64>,
    /// For each cell: (pin, kx, ky) with the shear kernel already multiplied by gain and area.
    scatter: Vec<Vec<(u32, f32, f32)>>,
}

impl Membrane {
    /// Builds the raster (cells within `raster_radius_mm` of the pad axis) and the kernels.
    pub fn new(params: MembraneParams, pins: Vec<[f64; 2]>, raster_radius_mm: f64) -> Self {
        let h = params.cell_mm;
        let n = (raster_radius_mm / h).ceil() as i64;
        let mut cells = Vec::new();
        let mut sag = Vec::new();
        let r = params.pad_radius_mm;
        for iy in -n..=n {
            for ix in -n..=n {
                let (x, y) = (ix as f64 * h, iy as f64 * h);
                let rho2 = x * x + y * y;
                if rho2 <= raster_radius_mm * raster_radius_mm && rho2 < r * r {
                    cells.push([x, y]);
                    sag.push(r - (r * r - rho2).sqrt());
                }
            }
        }
        let s = params.shear_sigma_mm;
        let cutoff2 = (3.0 * s) * (3.0 * s);
        let norm = params.shear_gain * h * h / (2.0 * std::f64::consts::PI * s * s) / (s * s);
        let scatter = cells
            .iter()
            .map(|c| {
                pins.iter()
                    .enumerate()
                    .filter_map(|(i, p)| {
                        let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
                        let d2 = dx * dx + dy * dy;
                        if d2 > cutoff2 {
                            return None;
                        }
                        let g = norm * (-d2 / (2.0 * s * s)).exp();
                        Some((i as u32, (g * dx) as f32, (g * dy) as f32))
                    })
                    .collect()
            })
            .collect();
        Self {
            params,
            pins,
            cells,
            sag,
            scatter,
        }
    }

    pub fn params(&self) -> &MembraneParams {
        &self.params
    }

    pub fn n_pins(&self) -> usize {
        self.pins.len()
    }

    pub fn pins(&self) -> &[[f64; 2]] {
        &self.pins
    }

    /// Cell centres in the sensor frame (mm).
    pub fn cells(&self) -> &[[f64; 2]] {
        &self.cells
    }

    /// Sag of the undeformed pad above its apex at each cell (mm).
    pub fn sag(&self) -> &[f64] {
        &self.sag
    }

    /// Pin displacements for one indentation field (`indentation.len() == cells().len()`),
    /// written as `[dx_0, dy_0, dx_1, …]` into `out` (len 2 × pins), in mm.
    pub fn displace(&self, indentation: &[f32], out: &mut [f32]) {
        out.iter_mut().for_each(|v| *v = 0.0);
        let mut volume = 0.0f64;
        let (mut cx, mut cy) = (0.0f64, 0.0f64);
        for (c, &depth) in indentation.iter().enumerate() {
            if depth <= 0.0 {
                continue;
            }
            volume += depth as f64;
            cx += depth as f64 * self.cells[c][0];
            cy += depth as f64 * self.cells[c][1];
            for &(pin, kx, ky) in &self.scatter[c] {
                out[2 * pin as usize] += depth * kx;
                out[2 * pin as usize + 1] += depth * ky;
            }
        }
        if volume <= 0.0 {
            return;
        }
        let (cx, cy) = (cx / volume, cy / volume);
        let v = volume * self.params.cell_mm * self.params.cell_mm;
        let amp = self.params.bulge_gain_mm * v / self.params.reference_volume_mm3;
        let l = self.params.bulge_length_mm;
        for (i, p) in self.pins.iter().enumerate() {
            let (dx, dy) = (p[0] - cx, p[1] - cy);
            let d = (dx * dx + dy * dy).sqrt();
            if d < 1e-9 {
                continue;
            }
            let profile = (d / l) * (1.0 - d / l).exp();
            out[2 * i] += (amp * profile * dx / d) as f32;
            out[2 * i + 1] += (amp * profile * dy / d) as f32;
        }
    }
}

/// Pins on a hexagonal lattice of `pitch_mm` with `rings` rings around a centre pin
/// (1 + 3·rings·(rings+1) pins: 127 for 6 rings), laid on the hemisphere of radius
/// `pad_radius_mm` so that lattice distance is arc length from the apex, then projected onto
/// the camera plane. `skip_centre` drops the centre pin.
pub fn hex_pins_on_dome(
    pitch_mm: f64,
    rings: i32,
    pad_radius_mm: f64,
    skip_centre: bool,
) -> Vec<[f64; 2]> {
    let mut pins = Vec::new();
    // Axial coordinates (q, r) with |q|, |r|, |q+r| <= rings, ordered ring by ring.
    for ring in 0..=rings {
        if ring == 0 {
            if !skip_centre {
                pins.push([0.0, 0.0]);
            }
            continue;
        }
        let dirs = [(1, 0), (0, 1), (-1, 1), (-1, 0), (0, -1), (1, -1)];
        let (mut q, mut r) = (ring * dirs[4].0, ring * dirs[4].1);
        for d in dirs {
            for _ in 0..ring {
                let x = pitch_mm * (q as f64 + r as f64 / 2.0);
                let y = pitch_mm * (r as f64) * 3f64.sqrt() / 2.0;
                let s = x.hypot(y);
                let proj = pad_radius_mm * (s / pad_radius_mm).sin();
                pins.push([x / s * proj, y / s * proj]);
                q += d.0;
                r += d.1;
            }
        }
    }
    pins
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_lattice_has_127_pins_within_pad() {
        let pins = hex_pins_on_dome(3.0, 6, 20.0, false);
        assert_eq!(pins.len(), 127);
        assert!(pins.iter().all(|p| p[0].hypot(p[1]) < 20.0));
        let pins18 = hex_pins_on_dome(8.0, 2, 20.0, true);
        assert_eq!(pins18.len(), 18);
    }
}
