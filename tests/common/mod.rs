//! Shared test cases: one definition per case with its expected answer.
#![allow(dead_code)]

use piezoflag::spec::ModelDefinition;
use piezoflag::structure::fem::{Beam, Element};
use piezoflag::system::Simulator;

/// β_n L of the clamped-free uniform beam (docs/model.md §1).
pub const BETA_L: [f64; 5] = [
    1.875104068711961,
    4.694091132974175,
    7.854757438237613,
    10.995540734875467,
    14.137_168_391_046_47,
];

/// Paper's fully covered model frequencies (Hz) (Tang, Dowell et al.; docs/model.md §1).
pub const FULLY_COVERED_HZ: [f64; 5] = [1.44, 9.02, 25.27, 49.5, 81.86];

/// Paper's partly covered model frequencies (Hz) (Tang, Dowell et al.).
pub const PARTLY_COVERED_HZ: [f64; 5] = [1.74, 8.67, 22.85, 45.53, 73.73];

/// Single-mode nonlinear coefficients (∫φ² = L, L = m = EI = 1): (α₁, α₂) of modes 1 and 2.
pub const SINGLE_MODE_ALPHA: [(f64, f64); 2] = [(40.4407, 4.5968), (13418.09, 144.7255)];

/// A uniform clamped beam of `elements` equal elements.
pub fn uniform_beam(length: f64, ei: f64, m: f64, elements: usize) -> Beam {
    let l = length / elements as f64;
    Beam {
        elements: (0..elements)
            .map(|e| Element {
                x0: e as f64 * l,
                length: l,
                bending_stiffness: ei,
                mass_per_length: m,
            })
            .collect(),
        nodes: (0..=elements).map(|e| e as f64 * l).collect(),
        point_masses: vec![],
    }
}

/// A bare aluminium strip (no sheets) in the model-file form.
pub fn bare_strip_toml() -> String {
    r#"
name = "bare_strip"
[substrate]
length = 0.513
width = 0.1016
thickness = 0.000375
density = 2840.0
modulus = 68.9e9
[modes]
count = 5
damping = 0.0
"#
    .to_string()
}

/// The partly covered example model.
pub fn partly_covered() -> ModelDefinition {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/partly_covered.toml"
    ))
    .unwrap();
    ModelDefinition::from_toml(&text).unwrap()
}

/// Relative error.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// Peak times and ln|peak| of |w_tip| over [t0, t1], sampled every `dt`.
pub fn log_peaks(sim: &mut Simulator, t0: f64, t1: f64, dt: f64) -> Vec<(f64, f64)> {
    sim.advance_to(t0).unwrap();
    let mut w = Vec::new();
    let mut t = t0;
    while t < t1 {
        t += dt;
        sim.advance_to(t).unwrap();
        w.push((t, sim.tip().deflection));
    }
    let mut peaks = Vec::new();
    for k in 1..w.len() - 1 {
        let (a, b, c) = (w[k - 1].1, w[k].1, w[k + 1].1);
        if b > a && b >= c && b > 0.0 {
            // parabolic refinement of the peak
            let den = a - 2.0 * b + c;
            let d = if den != 0.0 { 0.5 * (a - c) / den } else { 0.0 };
            let peak = b - 0.25 * (a - c) * d;
            peaks.push((w[k].0 + d * dt, peak.ln()));
        }
    }
    peaks
}

pub fn slope(p: &[(f64, f64)]) -> f64 {
    let n = p.len() as f64;
    let (mx, my) = (
        p.iter().map(|v| v.0).sum::<f64>() / n,
        p.iter().map(|v| v.1).sum::<f64>() / n,
    );
    let sxy: f64 = p.iter().map(|v| (v.0 - mx) * (v.1 - my)).sum();
    let sxx: f64 = p.iter().map(|v| (v.0 - mx) * (v.0 - mx)).sum();
    sxy / sxx
}
