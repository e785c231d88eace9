//! The `piezoflag` command line.

pub mod export;

use crate::analysis::run::{RunOptions, run, summarise, write_csv};
use crate::spec::ModelDefinition;
use crate::system::{CoupledModel, PortMode, Simulator};
use clap::{Args, Parser, Subcommand};
use serde::Serialize;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Arc;

pub mod study;

/// Piezo-aeroelastic flapping-flag harvester: modes, simulation, FMU export.
#[derive(Debug, Parser)]
#[command(
    name = "piezoflag",
    version,
    about,
    after_help = "Without MODEL, every command uses the embedded default model (the paper's fully \
covered flag).\n\nExamples:\n  piezoflag modes\n  piezoflag modes examples/partly_covered.toml --json\n  \
piezoflag simulate examples/partly_covered.toml --duration 20 --set shaker.amplitude=4 --set shaker.frequency=8.6\n  \
piezoflag simulate --duration 5 --set initial.tip_deflection=0.05 --set modes.damping=0 --json"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// Model selection shared by the subcommands.
#[derive(Debug, Args)]
pub struct ModelArgs {
    /// Model definition file (TOML); the embedded default model when absent.
    pub model: Option<PathBuf>,
    /// Override a model value by its key path, e.g. --set shaker.amplitude=4 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl ModelArgs {
    pub(crate) fn load(&self) -> Result<ModelDefinition, String> {
        ModelDefinition::load(self.model.as_deref(), &self.set).map_err(|e| e.to_string())
    }
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Natural frequencies, generalised masses and mode shapes.
    #[command(
        after_help = "Examples:\n  piezoflag modes\n  piezoflag modes examples/partly_covered.toml --json --points 21"
    )]
    Modes {
        #[command(flatten)]
        model: ModelArgs,
        /// Print one JSON object (keys: frequencies_hz, generalized_masses_kg, shapes, …).
        #[arg(long)]
        json: bool,
        /// Number of stations for the printed mode shapes.
        #[arg(long, default_value_t = 11)]
        points: usize,
    },
    /// Write the model as an FMI 2.0 Co-Simulation FMU.
    #[command(
        after_help = "Examples:\n  piezoflag export -o fully_covered.fmu\n  piezoflag export \
examples/partly_covered.toml -o partly_covered.fmu --stop-time 20\n  piezoflag export -o flag_current.fmu --ports current"
    )]
    Export(export::ExportArgs),
    /// March the coupled model in time and summarise the steady state.
    #[command(
        after_help = "Examples:\n  piezoflag simulate examples/partly_covered.toml --duration 20 \
--set shaker.amplitude=4 --set shaker.frequency=8.6 --csv run.csv\n  piezoflag simulate --duration 10 \
--set nonlinear.inertia=off --json"
    )]
    Simulate {
        #[command(flatten)]
        model: ModelArgs,
        /// Simulated duration, s.
        #[arg(long)]
        duration: f64,
        /// Flow speed U, m/s (overrides flow.speed).
        #[arg(long)]
        u: Option<f64>,
        /// Sampling interval of histories, s.
        #[arg(long)]
        sample: Option<f64>,
        /// Length of the analysed steady-state window at the end, s (default 40 % of the run).
        #[arg(long)]
        window: Option<f64>,
        /// Write time histories to this CSV file.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Print the summary as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Harvesting study: forced vibration vs F0, power vs U per port, load-resistance sweep.
    #[command(subcommand)]
    Study(study::StudyCommand),
}

/// Run the CLI; returns the process exit code.
pub fn main_with_args(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Export(args) => export::run(&args),
        Command::Modes {
            model,
            json,
            points,
        } => modes(&model, json, points),
        Command::Simulate {
            model,
            duration,
            u,
            sample,
            window,
            csv,
            json,
        } => simulate(&model, duration, u, sample, window, csv, json),
        Command::Study(cmd) => study::main(cmd),
    }
}

#[derive(Serialize)]
struct ModesReport {
    model: String,
    frequencies_hz: Vec<f64>,
    generalized_masses_kg: Vec<f64>,
    normalisation: &'static str,
    stations_m: Vec<f64>,
    shapes: Vec<Vec<f64>>,
    ports: Vec<PortSummary>,
}

#[derive(Serialize)]
struct PortSummary {
    name: String,
    capacitance_f: f64,
    coupling_c_per_m: f64,
    modal_coupling_n_per_v: Vec<f64>,
}

fn build(def: &ModelDefinition) -> Result<CoupledModel, String> {
    CoupledModel::new(def).map_err(|e| e.to_string())
}

fn modes(args: &ModelArgs, json: bool, points: usize) -> Result<(), String> {
    if points < 2 {
        return Err(format!("--points {points}: expected at least 2 stations"));
    }
    let def = args.load()?;
    let model = build(&def)?;
    let m = model.modes();
    let l = m.length();
    let stations: Vec<f64> = (0..points)
        .map(|i| l * i as f64 / (points - 1) as f64)
        .collect();
    let shapes: Vec<Vec<f64>> = (0..m.count())
        .map(|i| stations.iter().map(|&x| m.eval(x).phi[i]).collect())
        .collect();
    let report = ModesReport {
        model: def.name.clone(),
        frequencies_hz: m.natural_frequencies(),
        generalized_masses_kg: m.generalized_masses.clone(),
        normalisation: "unit tip deflection, phi_i(L) = 1",
        stations_m: stations.clone(),
        shapes,
        ports: model
            .ports()
            .iter()
            .enumerate()
            .map(|(k, p)| PortSummary {
                name: p.name.clone(),
                capacitance_f: p.capacitance,
                coupling_c_per_m: p.coupling,
                modal_coupling_n_per_v: model.port_modal_coupling(k),
            })
            .collect(),
    };
    if json {
        println!("{}", serde_json::to_string_pretty(&report).unwrap());
        return Ok(());
    }
    println!(
        "model {} ({} elements, {} modes)",
        def.name,
        m.beam().elements.len(),
        m.count()
    );
    println!("{:>5} {:>12} {:>16}", "mode", "f (Hz)", "M_i (kg)");
    for i in 0..m.count() {
        println!(
            "{:>5} {:>12.4} {:>16.6e}",
            i + 1,
            report.frequencies_hz[i],
            report.generalized_masses_kg[i]
        );
    }
    println!("\nmode shapes (unit tip deflection):");
    print!("{:>9}", "x (m)");
    for i in 0..m.count() {
        print!(" {:>9}", format!("phi{}", i + 1));
    }
    println!();
    for (s, x) in stations.iter().enumerate() {
        print!("{x:>9.4}");
        for shape in &report.shapes {
            print!(" {:>9.4}", shape[s]);
        }
        println!();
    }
    if !report.ports.is_empty() {
        println!("\nports:");
        println!(
            "{:>12} {:>12} {:>12}  modal coupling (N/V)",
            "name", "C (nF)", "Θ (µC/m)"
        );
        for p in &report.ports {
            let mc: Vec<String> = p
                .modal_coupling_n_per_v
                .iter()
                .map(|c| format!("{c:.3e}"))
                .collect();
            println!(
                "{:>12} {:>12.3} {:>12.4}  {}",
                p.name,
                p.capacitance_f * 1e9,
                p.coupling_c_per_m * 1e6,
                mc.join(" ")
            );
        }
    }
    Ok(())
}

fn simulate(
    args: &ModelArgs,
    duration: f64,
    u: Option<f64>,
    sample: Option<f64>,
    window: Option<f64>,
    csv: Option<PathBuf>,
    json: bool,
) -> Result<(), String> {
    let mut def = args.load()?;
    if let Some(u) = u {
        if !(u.is_finite() && u >= 0.0) {
            return Err(format!("--u {u}: expected a finite flow speed ≥ 0 m/s"));
        }
        def.flow.speed = u;
    }
    let model = Arc::new(build(&def)?);
    let mut sim = Simulator::new(model.clone(), PortMode::Voltage).map_err(|e| e.to_string())?;
    let opts = RunOptions {
        duration,
        sample_interval: sample,
        window,
    };
    let tty = std::io::stderr().is_terminal();
    let (hist, div) = run(&mut sim, &opts, |f| {
        if tty {
            eprint!("\rsimulating {:>5.1} %", 100.0 * f);
        }
    })
    .map_err(|e| e.to_string())?;
    if tty {
        eprintln!();
    }
    if let Some(path) = &csv {
        let names: Vec<String> = model.ports().iter().map(|p| p.name.clone()).collect();
        let file =
            std::fs::File::create(path).map_err(|e| format!("--csv {}: {e}", path.display()))?;
        let mut w = std::io::BufWriter::new(file);
        write_csv(&hist, &names, &mut w).map_err(|e| format!("--csv {}: {e}", path.display()))?;
    }
    let r = summarise(&sim, &hist, div, window);
    if json {
        println!("{}", serde_json::to_string_pretty(&r).unwrap());
        return Ok(());
    }
    println!(
        "model {}  U = {} m/s  simulated {:.3} s",
        r.model, r.flow_speed_m_s, r.duration_s
    );
    match &r.divergence {
        Some(d) => println!(
            "response: NOT bounded: diverged at t = {:.4} s with |w_tip|/L = {:.3} ({})",
            d.time_s, d.tip_ratio, d.reason
        ),
        None => println!(
            "response: bounded{}",
            if r.steady_state {
                ", steady"
            } else {
                " (not yet steady)"
            }
        ),
    }
    println!(
        "tip amplitude w/L           {:.5}",
        r.tip_amplitude_over_length
    );
    println!(
        "tip acceleration amplitude  {:.4} g",
        r.tip_acceleration_amplitude_g
    );
    println!(
        "dominant frequency          {:.4} Hz",
        r.dominant_frequency_hz
    );
    println!(
        "3f/1f harmonic ratio        displacement {:.4}, acceleration {:.4}",
        r.displacement_harmonic_ratio, r.acceleration_harmonic_ratio
    );
    let shares: Vec<String> = r
        .displacement_mode_shares
        .iter()
        .map(|s| format!("{:.1}%", 100.0 * s))
        .collect();
    println!("displacement modal shares   {}", shares.join(" "));
    println!(
        "{:>12} {:>14} {:>12} {:>14}",
        "port", "V ampl (V)", "V rms (V)", "P mean (W)"
    );
    for p in &r.ports {
        println!(
            "{:>12} {:>14.5} {:>12.5} {:>14.5e}",
            p.name, p.voltage_amplitude_v, p.voltage_rms_v, p.mean_power_w
        );
    }
    println!(
        "energy balance residual     {:.3e} (relative)",
        r.energy_balance_residual
    );
    Ok(())
}
