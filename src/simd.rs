//! Reset of the CPU's vector-register state after dense linear algebra.
//!
//! faer's AVX/AVX-512 kernels (runtime-dispatched) can leave the upper halves of the vector
//! registers in use when they return. On Intel cores every later *legacy-SSE* instruction —
//! all of this crate's scalar f64 code, compiled for the x86-64 baseline — then pays a state
//! transition or a false dependency on those registers, whereas glibc's `exp`/`log` run
//! VEX-encoded code: the mix is slow. Measured on this project's CI machine (Xeon with
//! AVX-512): a diode-bridge solve took 5.6 µs instead of 0.56 µs in any process that had built
//! a model, and a step of the fully covered flag with 24 Shockley-diode bridges 350 µs instead
//! of 41 µs. A `vzeroupper` at the end of the model build did not help (the state was dirty
//! again when the constructor had returned), so [`crate::system::Simulator::advance_to`] issues
//! it on entry, before its scalar loops (about a nanosecond; harmless where nothing was dirty).
//!
//! Reference: Intel® 64 and IA-32 Architectures Optimization Reference Manual, "Mixing AVX
//! code with SSE code".

/// Clear the upper halves of the vector registers (`vzeroupper`) when the CPU has AVX; a no-op
/// elsewhere. Call before long runs of scalar code that may follow dense linear algebra.
pub fn clear_upper_vector_state() {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: `zero_upper` needs AVX, which the CPU has (checked just above).
        unsafe { zero_upper() }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn zero_upper() {
    std::arch::x86_64::_mm256_zeroupper();
}
