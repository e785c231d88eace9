//! Signal analysis of uniformly sampled histories: amplitude, RMS, dominant frequency and
//! harmonic content.
//!
//! The spectrum is the FFT of the Hann-windowed, mean-removed signal, zero-padded to at least 8×
//! its length; a peak's frequency is refined by parabolic interpolation of the log-magnitude, and
//! its amplitude is the largest windowed magnitude within ±2 bins of the original resolution
//! (corrected by the window's coherent gain ½).

use rustfft::{FftPlanner, num_complex::Complex};

/// Half the peak-to-peak range.
pub fn amplitude(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    0.5 * (hi - lo)
}

/// Root mean square.
pub fn rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

/// Arithmetic mean.
pub fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    x.iter().sum::<f64>() / x.len() as f64
}

/// One-sided amplitude spectrum of a signal sampled every `dt` seconds.
#[derive(Debug, Clone)]
pub struct Spectrum {
    /// Frequency resolution of the padded spectrum, Hz.
    pub df: f64,
    /// Frequency resolution of the unpadded record, 1/T, Hz.
    pub resolution: f64,
    /// Amplitude per bin (sinusoid amplitude units).
    pub amplitudes: Vec<f64>,
}

impl Spectrum {
    /// Spectrum of `x` (mean removed, Hann window, zero-padded).
    pub fn new(x: &[f64], dt: f64) -> Self {
        let n = x.len().max(2);
        let nfft = (8 * n).next_power_of_two();
        let m = mean(x);
        let mut buf: Vec<Complex<f64>> = (0..nfft)
            .map(|i| {
                if i < x.len() {
                    let w =
                        0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / (n - 1) as f64).cos();
                    Complex::new((x[i] - m) * w, 0.0)
                } else {
                    Complex::new(0.0, 0.0)
                }
            })
            .collect();
        FftPlanner::new().plan_fft_forward(nfft).process(&mut buf);
        // coherent gain of the Hann window is ½: amplitude = 2|X|/(n·½)
        let scale = 4.0 / n as f64;
        Spectrum {
            df: 1.0 / (nfft as f64 * dt),
            resolution: 1.0 / (n as f64 * dt),
            amplitudes: buf[..nfft / 2].iter().map(|c| c.norm() * scale).collect(),
        }
    }

    /// Frequency (Hz) of the largest peak above `min_hz`, refined by parabolic interpolation.
    pub fn dominant_frequency(&self, min_hz: f64) -> Option<f64> {
        let start = ((min_hz / self.df).ceil() as usize).max(1);
        if start + 1 >= self.amplitudes.len() {
            return None;
        }
        let (k, &a) = self.amplitudes[start..self.amplitudes.len() - 1]
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(i, a)| (i + start, a))?;
        if a <= 0.0 {
            return None;
        }
        let (l, c, r) = (
            self.amplitudes[k - 1].max(1e-300).ln(),
            a.ln(),
            self.amplitudes[k + 1].max(1e-300).ln(),
        );
        let denom = l - 2.0 * c + r;
        let delta = if denom.abs() > 0.0 {
            0.5 * (l - r) / denom
        } else {
            0.0
        };
        Some((k as f64 + delta.clamp(-0.5, 0.5)) * self.df)
    }

    /// Amplitude of the component at `f` Hz (largest bin within ±2 resolution bins).
    pub fn amplitude_at(&self, f: f64) -> f64 {
        let half = 2.0 * self.resolution;
        let lo = ((f - half) / self.df).floor().max(0.0) as usize;
        let hi = (((f + half) / self.df).ceil() as usize).min(self.amplitudes.len() - 1);
        if lo > hi {
            return 0.0;
        }
        self.amplitudes[lo..=hi].iter().cloned().fold(0.0, f64::max)
    }
}

/// Ratio of the 3f to the 1f component of `x` at fundamental `f`.
pub fn harmonic_ratio(x: &[f64], dt: f64, f: f64) -> f64 {
    let s = Spectrum::new(x, dt);
    let a1 = s.amplitude_at(f);
    if a1 > 0.0 {
        s.amplitude_at(3.0 * f) / a1
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_frequency_amplitude_and_harmonic() {
        let dt = 1e-3;
        let x: Vec<f64> = (0..8000)
            .map(|i| {
                let t = i as f64 * dt;
                2.0 * (2.0 * std::f64::consts::PI * 6.53 * t).sin()
                    + 0.2 * (2.0 * std::f64::consts::PI * 19.59 * t + 0.3).sin()
            })
            .collect();
        let s = Spectrum::new(&x, dt);
        let f = s.dominant_frequency(0.5).unwrap();
        assert!((f - 6.53).abs() < 0.01, "f = {f}");
        let a = s.amplitude_at(f);
        assert!((a - 2.0).abs() < 0.02, "amplitude {a}");
        let r = harmonic_ratio(&x, dt, f);
        assert!((r - 0.1).abs() < 0.003, "ratio {r}");
        let pure: Vec<f64> = (0..1000).map(|i| 2.0 * (i as f64 * 0.0631).sin()).collect();
        assert!((amplitude(&pure) - 2.0).abs() < 1e-3);
        assert!((rms(&[3.0, -3.0]) - 3.0).abs() < 1e-15);
    }
}
