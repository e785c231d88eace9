//! piezoflag: the coupled structure–aerodynamics–piezoelectric model of a flapping-flag energy
//! harvester, and its export as an FMI 2.0 or FMI 3.0 Co-Simulation FMU. The model, its equations and
//! references are described in `docs/model.md`.
//!
//! Layers (each knows only those below it):
//! - [`spec`]: the model definition file (serde, validation);
//! - [`structure`]: laminated-beam FEM, natural modes, the geometrically exact beam (default)
//!   and the cubic model's nonlinear modal coefficients;
//! - [`electric`]: piezo sheets, ports and built-in loads;
//! - [`system`]: the coupled modal + electric equations and the RK4 integrator;
//! - [`aero`]: the discrete-time 3-D vortex lattice (Hall 1994; Tang, Yamamoto & Dowell 2003);
//! - [`analysis`]: time-domain runs, summaries, spectra, linear flutter;
//! - [`plot`]: PNG line plots with an embedded font;
//! - [`simd`]: the vector-register reset after faer's kernels (a measured 10× effect);
//! - [`fmi_core`]: the one FMI core (lifecycle, error states, logger, FMU-state envelope, panic
//!   guard) behind [`fmi2`], [`fmi3`]: the generic FMI 2.0 and 3.0 Co-Simulation layers (no
//!   physics);
//! - [`fmu`]: the exported model: variable table, descriptions, bridge, packaging;
//! - [`cli`]: the `piezoflag` command line.

/// `impl Clone` for a struct whose `clone_from` clones field by field into the existing
/// fields, so that the vectors keep their allocations (a derived `Clone` replaces the whole
/// value). The field list is destructured without `..`: a field added to the struct and not
/// to the list does not compile.
macro_rules! clone_fieldwise {
    ($ty:ident { $($field:ident),* $(,)? }) => {
        impl Clone for $ty {
            fn clone(&self) -> Self {
                let $ty { $($field),* } = self;
                $ty { $($field: $field.clone()),* }
            }
            fn clone_from(&mut self, source: &Self) {
                let $ty { $($field),* } = self;
                $($field.clone_from(&source.$field);)*
            }
        }
    };
}

pub mod aero;
pub mod analysis;
pub mod cli;
pub mod electric;
pub mod fmi2;
pub mod fmi3;
pub mod fmi_core;
pub mod fmu;
pub(crate) mod numeric;
pub mod plot;
pub mod simd;
pub mod spec;
pub mod structure;
pub mod system;
