//! Geometry and Biot–Savart kernels of the planar vortex-ring lattice.
//!
//! All vortices lie in the plane z = 0 of the undeformed plate (linearised theory), so only the
//! normal (z) component of the induced velocity is needed. For a straight segment A→B of unit
//! circulation the Biot–Savart law gives at a point P of the plane (Katz & Plotkin, *Low-Speed
//! Aerodynamics*, eq. 10.115)
//!
//! ```text
//! w = 1/(4π) · (r₁ × r₂)_z / |r₁ × r₂|² · r₀ · (r₁/|r₁| − r₂/|r₂|),   r₀ = B − A, r₁ = P − A, r₂ = P − B
//! ```
//!
//! and for the 2-D (infinite-span) lattice a point vortex of unit clockwise circulation at x_v
//! induces w = −1/(2π (x − x_v)) at x. A ring (i, j) runs A = (x_a, y_j) → (x_a, y_{j+1}) →
//! (x_b, y_{j+1}) → (x_b, y_j) → A, so a positive ring circulation puts a +y bound vortex on its
//! leading segment, which by Kutta–Joukowski (ρ U x̂ × Γ ŷ = ρ U Γ ẑ) lifts upwards (+z, the sense
//! of positive w).
//!
//! Plate ring i (0-based, i < N_x) has its leading segment at x = iΔx + Δx/4 and its trailing
//! segment at (i+1)Δx + Δx/4, collocation point at iΔx + 3Δx/4; wake row k has its leading segment
//! at L + kΔx + Δx/4. Strips: N_y strips between edges y_0 < … < y_{N_y}, uniform or
//! cosine-clustered. Uniform strips are by default inset by ¼ of a strip width at each side edge
//! (Hough's rule), with collocation at the strip midpoints; cosine strips
//! y_j = −s cos(πj/N_y) are not inset and use Lan's interlaced collocation points
//! y_c = −s cos(π(j + ½)/N_y). Both converge fast in N_y (tests: C_Lα within 0.2 % of the
//! converged values at 16 × 16), the plain midpoint rule without inset only like 1/N_y.

use super::AeroError;
use crate::spec::{AeroOptions, SpanwiseSpacing};
use std::f64::consts::PI;

/// Below this |r₁ × r₂|² (relative) the point is taken to lie on the segment's line: w = 0.
const CORE: f64 = 1e-20;

/// The lattice geometry (independent of flow speed and motion).
#[derive(Debug, Clone)]
pub struct Lattice {
    /// Chordwise rings N_x.
    pub nx: usize,
    /// Spanwise strips N_y (1 in 2-D mode).
    pub ny: usize,
    /// Symmetric strip unknowns N_s = ⌈N_y/2⌉.
    pub ns: usize,
    /// Wake rows N_w.
    pub nw: usize,
    /// Ring length Δx = L/N_x, m.
    pub dx: f64,
    /// Plate length L, m.
    pub length: f64,
    /// Strip edges y_0..y_{N_y}, m (3-D only; in 2-D mode `[−b/2, b/2]`).
    pub y_edges: Vec<f64>,
    /// Collocation y of each full strip, m: the strip midpoint for uniform spacing, the
    /// interlaced cosine point −s′ cos(π(j + ½)/N_y) for cosine spacing (Lan's rule).
    pub y_col: Vec<f64>,
    /// Infinite-span (2-D) lattice.
    pub two_d: bool,
}

impl Lattice {
    /// Build and check the geometry.
    pub fn new(length: f64, span: f64, opts: &AeroOptions) -> Result<Self, AeroError> {
        if !(length.is_finite() && length > 0.0) {
            return Err(AeroError::InvalidGeometry {
                name: "length",
                value: length,
            });
        }
        if !(span.is_finite() && span > 0.0) {
            return Err(AeroError::InvalidGeometry {
                name: "span",
                value: span,
            });
        }
        let check = |name: &'static str, v: usize, max: usize| {
            if v < 1 || v > max {
                Err(AeroError::InvalidOption {
                    name,
                    value: v as f64,
                    expected: format!("an integer in 1..={max}"),
                })
            } else {
                Ok(())
            }
        };
        check("aero.chordwise", opts.chordwise, 2000)?;
        check("aero.wake_rows", opts.wake_rows, 200_000)?;
        if !opts.two_dimensional {
            check("aero.spanwise", opts.spanwise, 400)?;
        }
        if !(opts.relaxation.is_finite() && (0.0..=1.0).contains(&opts.relaxation)) {
            return Err(AeroError::InvalidOption {
                name: "aero.relaxation",
                value: opts.relaxation,
                expected: "a factor in [0, 1]".into(),
            });
        }
        let nx = opts.chordwise;
        let (ny, y_edges, y_col) = if opts.two_dimensional {
            (1, vec![-0.5 * span, 0.5 * span], vec![0.0])
        } else {
            let ny = opts.spanwise;
            // Tip strip width as a fraction f of the lattice half-span s'.
            let (unit, f): (Vec<f64>, f64) = match opts.spanwise_spacing {
                SpanwiseSpacing::Uniform => (
                    (0..=ny)
                        .map(|j| -1.0 + 2.0 * j as f64 / ny as f64)
                        .collect(),
                    2.0 / ny as f64,
                ),
                SpanwiseSpacing::Cosine => (
                    (0..=ny)
                        .map(|j| -(PI * j as f64 / ny as f64).cos())
                        .collect(),
                    1.0 - (PI / ny as f64).cos(),
                ),
            };
            // The inset is Hough's rule for uniform strips; cosine strips use Lan's interlaced
            // collocation points instead (an inset on top of it over-corrects).
            let semi = if opts.tip_inset && opts.spanwise_spacing == SpanwiseSpacing::Uniform {
                0.5 * span / (1.0 + 0.25 * f)
            } else {
                0.5 * span
            };
            let mut e: Vec<f64> = unit.iter().map(|u| u * semi).collect();
            // Exact mirror symmetry (cosine values are not bit-symmetric).
            for j in 0..=ny / 2 {
                let a = 0.5 * (e[ny - j] - e[j]);
                e[j] = -a;
                e[ny - j] = a;
            }
            if ny.is_multiple_of(2) {
                e[ny / 2] = 0.0;
            }
            let mut yc: Vec<f64> = match opts.spanwise_spacing {
                SpanwiseSpacing::Uniform => (0..ny).map(|j| 0.5 * (e[j] + e[j + 1])).collect(),
                SpanwiseSpacing::Cosine => (0..ny)
                    .map(|j| -semi * (PI * (j as f64 + 0.5) / ny as f64).cos())
                    .collect(),
            };
            for j in 0..ny.div_ceil(2) {
                let a = 0.5 * (yc[ny - 1 - j] - yc[j]);
                yc[j] = -a;
                yc[ny - 1 - j] = a;
            }
            if ny % 2 == 1 {
                yc[ny / 2] = 0.0;
            }
            (ny, e, yc)
        };
        Ok(Lattice {
            nx,
            ny,
            ns: ny.div_ceil(2),
            nw: opts.wake_rows,
            dx: length / nx as f64,
            length,
            y_edges,
            y_col,
            two_d: opts.two_dimensional,
        })
    }

    /// x of the leading segment of plate ring i (the panel's ¼ point), m.
    pub fn x_vortex(&self, i: usize) -> f64 {
        (i as f64 + 0.25) * self.dx
    }

    /// x of the collocation point of plate ring i (the panel's ¾ point), m.
    pub fn x_colloc(&self, i: usize) -> f64 {
        (i as f64 + 0.75) * self.dx
    }

    /// x of the leading segment of wake row k, m.
    pub fn x_wake(&self, k: usize) -> f64 {
        self.length + (k as f64 + 0.25) * self.dx
    }

    /// Width of full strip j, m (the span b in 2-D mode).
    pub fn strip_width(&self, j: usize) -> f64 {
        self.y_edges[j + 1] - self.y_edges[j]
    }

    /// y of the collocation point of full strip j, m.
    pub fn y_colloc(&self, j: usize) -> f64 {
        self.y_col[j]
    }

    /// Symmetric unknown of full strip j.
    pub fn sym(&self, j: usize) -> usize {
        j.min(self.ny - 1 - j)
    }

    /// Summed width of the full strips of symmetric unknown s, m.
    pub fn sym_width(&self, s: usize) -> f64 {
        (0..self.ny)
            .filter(|&j| self.sym(j) == s)
            .map(|j| self.strip_width(j))
            .sum()
    }

    /// Normal velocity at (px, py) induced by a unit ring spanning x_a..x_b on full strip j: its
    /// four segments (x_a, y_0)→(x_a, y_1)→(x_b, y_1)→(x_b, y_0)→(x_a, y_0), each corner's
    /// distance to the point computed once for the two segments that share it.
    pub fn ring(&self, xa: f64, xb: f64, j: usize, px: f64, py: f64) -> f64 {
        if self.two_d {
            return vortex2d(xa, px) - vortex2d(xb, px);
        }
        let (y0, y1) = (self.y_edges[j], self.y_edges[j + 1]);
        let corner = |x: f64, y: f64| Corner::new((px - x, py - y));
        let (c0, c1, c2, c3) = (
            corner(xa, y0),
            corner(xa, y1),
            corner(xb, y1),
            corner(xb, y0),
        );
        segment_from(&c0, &c1)
            + segment_from(&c1, &c2)
            + segment_from(&c2, &c3)
            + segment_from(&c3, &c0)
    }

    /// Normal velocity at (px, py) of a unit semi-infinite ring on strip j: a bound segment at x_a
    /// and two trailing legs to x = +∞ (the steady wake of constant strength).
    pub fn semi_infinite_ring(&self, xa: f64, j: usize, px: f64, py: f64) -> f64 {
        if self.two_d {
            return vortex2d(xa, px);
        }
        let (y0, y1) = (self.y_edges[j], self.y_edges[j + 1]);
        segment((xa, y0), (xa, y1), (px, py))
            + semi_infinite_x((xa, y1), 1.0, (px, py))
            + semi_infinite_x((xa, y0), -1.0, (px, py))
    }

    /// Normal velocity at symmetric collocation point (i', s') of a unit symmetric plate ring
    /// (x_a..x_b) with unknown s: the sum over its mirror strips.
    pub fn sym_ring(&self, xa: f64, xb: f64, s: usize, px: f64, py: f64) -> f64 {
        let j2 = self.ny - 1 - s;
        let mut w = self.ring(xa, xb, s, px, py);
        if j2 != s {
            w += self.ring(xa, xb, j2, px, py);
        }
        w
    }

    /// Collocation points of the symmetric unknowns (one half of the span), index i·N_s + s.
    pub fn sym_colloc(&self) -> Vec<(usize, f64, f64)> {
        let mut v = Vec::with_capacity(self.nx * self.ns);
        for i in 0..self.nx {
            for s in 0..self.ns {
                v.push((i, self.x_colloc(i), self.y_colloc(s)));
            }
        }
        v
    }
}

/// 2-D unit clockwise point vortex at x_v: normal velocity at x.
fn vortex2d(xv: f64, x: f64) -> f64 {
    let d = x - xv;
    if d == 0.0 { 0.0 } else { -1.0 / (2.0 * PI * d) }
}

/// The vector r = p − a from a vortex corner a to the field point p, its length |r| and the
/// unit vector r/|r| (zero at the corner itself).
struct Corner {
    r: (f64, f64),
    length: f64,
    unit: (f64, f64),
}

impl Corner {
    #[inline(always)]
    fn new(r: (f64, f64)) -> Self {
        // the square of any physical distance (m) is far from overflow and underflow
        let length = (r.0 * r.0 + r.1 * r.1).sqrt();
        let inv = if length > 0.0 { 1.0 / length } else { 0.0 };
        Corner {
            r,
            length,
            unit: (r.0 * inv, r.1 * inv),
        }
    }
}

/// Normal velocity at p of a unit straight vortex segment a→b in the plane.
fn segment(a: (f64, f64), b: (f64, f64), p: (f64, f64)) -> f64 {
    segment_from(
        &Corner::new((p.0 - a.0, p.1 - a.1)),
        &Corner::new((p.0 - b.0, p.1 - b.1)),
    )
}

/// Biot–Savart for the segment a→b from the corners r₁ = p − a and r₂ = p − b:
/// w = (r₁ × r₂)_z / (4π |r₁ × r₂|²) · r₀·(r₁/|r₁| − r₂/|r₂|), r₀ = b − a, zero inside the
/// vortex core (|r₁ × r₂|² ≤ CORE |r₀|² (|r₁|² + |r₂|²)) and at a corner.
#[inline(always)]
fn segment_from(a: &Corner, b: &Corner) -> f64 {
    let (r1, r2) = (a.r, b.r);
    let (l1, l2) = (a.length, b.length);
    let r0 = (r1.0 - r2.0, r1.1 - r2.1);
    let cross = r1.0 * r2.1 - r1.1 * r2.0;
    let scale = (r0.0 * r0.0 + r0.1 * r0.1) * (l1 * l1 + l2 * l2);
    if cross * cross <= CORE * scale || l1 == 0.0 || l2 == 0.0 {
        return 0.0;
    }
    let dot = r0.0 * (a.unit.0 - b.unit.0) + r0.1 * (a.unit.1 - b.unit.1);
    dot / (4.0 * PI * cross)
}

/// Normal velocity at p of a unit semi-infinite vortex line through a along ±x̂: direction
/// `sign` = +1 runs from a to +∞, −1 from +∞ to a.
fn semi_infinite_x(a: (f64, f64), sign: f64, p: (f64, f64)) -> f64 {
    let Corner {
        r: r1, length: l1, ..
    } = Corner::new((p.0 - a.0, p.1 - a.1));
    let h = r1.1; // (x̂ × r₁)_z
    if h.abs() <= 1e-10 * l1 || l1 == 0.0 {
        return 0.0;
    }
    // Line from a to +∞ along x̂: w = (x̂×r₁)_z/|x̂×r₁|² (1 + x̂·r₁/|r₁|)/(4π).
    let w_plus = (1.0 + r1.0 / l1) / (4.0 * PI * h);
    sign * w_plus
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_segment_matches_2d_vortex() {
        // A ±1e4 m long +y segment looks like a 2-D clockwise vortex from 0.3 m away.
        let w = segment((0.0, -1e4), (0.0, 1e4), (0.3, 0.0));
        let w2 = vortex2d(0.0, 0.3);
        assert!((w / w2 - 1.0).abs() < 1e-6, "{w} vs {w2}");
    }

    #[test]
    fn semi_infinite_is_limit_of_long_segment() {
        let p = (0.4, 0.7);
        let long = segment((0.1, 0.2), (1e7, 0.2), p);
        let semi = semi_infinite_x((0.1, 0.2), 1.0, p);
        assert!((long / semi - 1.0).abs() < 1e-6, "{long} vs {semi}");
        let back = segment((1e7, 0.2), (0.1, 0.2), p);
        assert!((back / semi_infinite_x((0.1, 0.2), -1.0, p) - 1.0).abs() < 1e-6);
    }
}
