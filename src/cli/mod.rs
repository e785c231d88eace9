//! The `piezoflag` command line.

pub mod export;
pub mod hysteresis;
pub mod limits;

use crate::analysis::flutter::{
    FlutterOptions, LinearStructure, MAX_FLUTTER_SPEEDS, flutter_analysis, plot_report,
    plot_root_locus,
};
use crate::analysis::run::{
    HistoryCsv, Recording, RunOptions, SampleSink, SteadyOptions, run_steady_with, run_with,
    summarise,
};
use crate::analysis::sweep::{SweepOptions, SweepReport};
use crate::spec::ModelDefinition;
use crate::system::{CoupledModel, PortMode, Simulator};
use clap::{Args, Parser, Subcommand};
use limits::num;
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
        /// Number of stations for the printed mode shapes, evenly spaced from the clamp to the
        /// tip: 2 to 10001.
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
--set shaker.amplitude=4 --set shaker.frequency=8.6 --csv run.csv\n  piezoflag simulate --u 23 --duration 10 --json\n  \
piezoflag simulate --u 23 --steady --set structure.kinematics=cubic --set nonlinear.inertia=off"
    )]
    Simulate {
        #[command(flatten)]
        model: ModelArgs,
        /// Simulated duration, s, above 0 and at most 1e5 (default 10); with --steady the
        /// longest duration (default 60).
        #[arg(long)]
        duration: Option<f64>,
        /// Detect the steady state: march in windows of --window seconds (default 3) until the
        /// tip amplitude changes by less than 1 % between windows (or the flag is at rest,
        /// w/L < 1e-5), up to --duration; the summary analyses the last window.
        #[arg(long)]
        steady: bool,
        /// Flow speed U, m/s, 0 to 100 (default: the model's flow.speed).
        #[arg(long)]
        u: Option<f64>,
        /// Sampling interval of histories, s, 1e-6 to 1 and at most --duration (default 1 ms,
        /// or finer so that the shaker frequency has at least 40 samples per period).
        #[arg(long)]
        sample: Option<f64>,
        /// Length of the analysed steady-state window at the end, s, above 0 and at most
        /// --duration (default 40 % of the run; with --steady 3). Memory holds this window and
        /// the one before it (at most 2 GiB of history).
        #[arg(long)]
        window: Option<f64>,
        /// Write the time histories to this CSV file, every sample, as the run goes.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Print the summary as one JSON object.
        #[arg(long)]
        json: bool,
        /// Step the RK4 march to every sample instead of sampling each step's continuous
        /// extension (splits the lattice steps at the samples; for comparisons).
        #[arg(long)]
        step_to_samples: bool,
    },
    /// Harvesting study: forced vibration vs F0, power vs U per port, load-resistance sweep.
    #[command(subcommand)]
    Study(study::StudyCommand),
    /// Linear flutter: eigenvalues of the linearised coupled discrete-time system versus U.
    #[command(
        after_help = "The structure includes the piezo circuits with their built-in loads \
(voltage ports); --mechanical drops them.\n\nExamples:\n  piezoflag flutter\n  \
piezoflag flutter examples/partly_covered.toml --u-min 10 --u-max 30 --json\n  \
piezoflag flutter --plot flutter.png --locus locus.png --csv flutter.csv"
    )]
    Flutter {
        #[command(flatten)]
        model: ModelArgs,
        /// Lowest speed, m/s, 0.1 to 100.
        #[arg(long, default_value_t = 2.0)]
        u_min: f64,
        /// Highest speed, m/s, above --u-min and at most 100.
        #[arg(long, default_value_t = 40.0)]
        u_max: f64,
        /// Speed step of the branch tracking, m/s, above 0; at most 10000 speeds from --u-min
        /// to --u-max.
        #[arg(long, default_value_t = 0.5)]
        u_step: f64,
        /// Width of the final bisection bracket of the flutter speed, m/s, 1e-6 to 10.
        #[arg(long, default_value_t = 0.01)]
        tolerance: f64,
        /// Purely mechanical structure (no circuit states).
        #[arg(long)]
        mechanical: bool,
        /// Print one JSON object (keys: flutter_speed_m_s, flutter_frequency_hz, branches, …).
        #[arg(long)]
        json: bool,
        /// Draw Re s and frequency vs U (two panels) to this PNG.
        #[arg(long, value_name = "FILE.png")]
        plot: Option<PathBuf>,
        /// Draw the root locus (frequency vs Re s) to this PNG.
        #[arg(long, value_name = "FILE.png")]
        locus: Option<PathBuf>,
        /// Write the branches as a table to this CSV: one row per branch and speed (mode,
        /// speed_m_s, real_per_s, frequency_hz, damping_ratio).
        #[arg(long, value_name = "FILE.csv")]
        csv: Option<PathBuf>,
    },
    /// Sweep the flow speed with continuation: LCO amplitude, frequency, voltages and power vs U.
    #[command(
        after_help = "Each speed continues from the end state of the previous one (same simulator, \
wake kept). A point that diverges is reported as 'no bounded response at U = ...', one that \
leaves the flat lattice's range (aero.max_rotation) as 'no physical response at U = ...'; the \
upward leg stops there, the downward leg starts from the last bounded state and continues past \
such points.\n\nExamples:\n  piezoflag sweep --u 18:26:1 --up-down\n  \
piezoflag sweep examples/partly_covered.toml --u 15:25:2 --json --csv sweep.csv --plot sweep.png"
    )]
    Sweep {
        #[command(flatten)]
        model: ModelArgs,
        /// Speeds START:STOP:STEP, m/s: START < STOP, each 0 or 0.001 to 100, STEP above 0, at
        /// most 10000 speeds (required).
        #[arg(long, value_name = "START:STOP:STEP")]
        u: String,
        /// After the upward leg, sweep back down (hysteresis).
        #[arg(long)]
        up_down: bool,
        /// Longest simulated time per speed, s, above 0 and at most 1e5.
        #[arg(long, default_value_t = 20.0)]
        duration_per_point: f64,
        /// Steady-state window, s, above 0 and at most 1e5 (cut to --duration-per-point): a
        /// point ends when its amplitude changes by less than --tolerance between windows.
        #[arg(long, default_value_t = 2.0)]
        window: f64,
        /// Relative amplitude change between windows that counts as steady, above 0 and at
        /// most 1.
        #[arg(long, default_value_t = 0.01)]
        tolerance: f64,
        /// Sampling interval of histories, s, 1e-6 to 1 and at most the window (default 1 ms,
        /// or finer so that the shaker frequency has at least 40 samples per period).
        #[arg(long)]
        sample: Option<f64>,
        /// After a point that ended at rest, add SEED·L to q₁ before the next point, w/L, 0 to
        /// 0.1 (0: off).
        #[arg(long, default_value_t = 1e-4)]
        seed: f64,
        /// Print one JSON object (keys: points[].speed_m_s, tip_amplitude_over_length, …).
        #[arg(long)]
        json: bool,
        /// Write the table to this CSV file.
        #[arg(long, value_name = "FILE.csv")]
        csv: Option<PathBuf>,
        /// Draw amplitude and frequency vs U (up and down legs) to this PNG.
        #[arg(long, value_name = "FILE.png")]
        plot: Option<PathBuf>,
    },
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
            steady,
            u,
            sample,
            window,
            csv,
            json,
            step_to_samples,
        } => simulate(
            &model,
            duration,
            steady,
            u,
            sample,
            window,
            csv,
            [json, step_to_samples],
        ),
        Command::Study(cmd) => study::main(cmd),
        Command::Flutter {
            model,
            u_min,
            u_max,
            u_step,
            tolerance,
            mechanical,
            json,
            plot,
            locus,
            csv,
        } => flutter(
            &model,
            FlutterOptions {
                u_min,
                u_max,
                u_step,
                tolerance,
            },
            mechanical,
            json,
            [plot, locus, csv],
        ),
        Command::Sweep {
            model,
            u,
            up_down,
            duration_per_point,
            window,
            tolerance,
            sample,
            seed,
            json,
            csv,
            plot,
        } => sweep(
            &model,
            &u,
            up_down,
            duration_per_point,
            window,
            tolerance,
            sample,
            seed,
            json,
            csv,
            plot,
        ),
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

/// Pretty JSON of a report.
pub(crate) fn to_json(value: &impl Serialize) -> Result<String, String> {
    serde_json::to_string_pretty(value).map_err(|e| format!("JSON output: {e}"))
}

/// A CSV table in memory (quoted fields where needed), for writing in one piece.
pub(crate) fn csv_table(
    head: &[String],
    rows: impl IntoIterator<Item = Vec<String>>,
) -> Result<Vec<u8>, String> {
    let err = |e: csv::Error| format!("CSV output: {e}");
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(head).map_err(err)?;
    for r in rows {
        w.write_record(&r).map_err(err)?;
    }
    w.into_inner().map_err(|e| format!("CSV output: {e}"))
}

fn modes(args: &ModelArgs, json: bool, points: usize) -> Result<(), String> {
    if !(2..=limits::MAX_POINTS).contains(&points) {
        return Err(format!(
            "--points {points}: expected 2 to {} stations",
            limits::MAX_POINTS
        ));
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
        println!("{}", to_json(&report)?);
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

#[allow(clippy::too_many_arguments)]
fn simulate(
    args: &ModelArgs,
    duration: Option<f64>,
    steady: bool,
    u: Option<f64>,
    sample: Option<f64>,
    window: Option<f64>,
    csv: Option<PathBuf>,
    [json, step_to_samples]: [bool; 2],
) -> Result<(), String> {
    let duration = limits::TIME.check_opt("--duration", duration)?;
    let window = limits::TIME.check_opt("--window", window)?;
    let sample = limits::SAMPLE.check_opt("--sample", sample)?;
    let u = limits::SPEED.check_opt("--u", u)?;
    let steady_defaults = SteadyOptions::default();
    let total = duration.unwrap_or(if steady {
        steady_defaults.max_duration
    } else {
        10.0
    });
    for (name, v) in [("--window", window), ("--sample", sample)] {
        if let Some(v) = v
            && v > total
        {
            return Err(format!(
                "{name} {}: expected at most --duration {} s",
                num(v),
                num(total)
            ));
        }
    }
    let mut def = args.load()?;
    match u {
        Some(u) => def.flow.speed = u,
        None => {
            limits::SPEED.check("flow.speed", def.flow.speed)?;
        }
    }
    // what is kept in memory: the analysed window and the one before it (with --steady: the
    // last two windows and the one being marched), never the whole run
    let (keep, keep_what) = match (window, steady) {
        (Some(w), false) => (2.0 * w, format!("--window {} s", num(w))),
        (Some(w), true) => (3.0 * w, format!("--window {} s", num(w))),
        (None, false) => (
            0.8 * total,
            format!("--duration {} s (window 40 % of it)", num(total)),
        ),
        (None, true) => (
            3.0 * steady_defaults.window.min(total),
            format!("the default --window of {} s", num(steady_defaults.window)),
        ),
    };
    limits::check_run(&def, "--duration", total, sample, (keep, &keep_what))?;
    limits::check_steps(
        &def,
        total,
        def.flow.speed,
        &format!("--duration {} s", num(total)),
    )?;
    let model = Arc::new(build(&def)?);
    let mut sim = Simulator::new(model.clone(), PortMode::Voltage).map_err(|e| e.to_string())?;
    sim.set_dense_output(!step_to_samples);
    let tty = std::io::stderr().is_terminal();
    let show = |f: f64| {
        if tty {
            eprint!("\rsimulating {:>5.1} %", 100.0 * f);
        }
    };
    let csv_err = |e: std::io::Error| {
        format!(
            "--csv {}: {e}",
            csv.as_deref().unwrap_or(std::path::Path::new("")).display()
        )
    };
    let mut table = match &csv {
        Some(path) => {
            let names: Vec<String> = model.ports().iter().map(|p| p.name.clone()).collect();
            let bridged: Vec<bool> = model.ports().iter().map(|p| p.bridge.is_some()).collect();
            let file = std::fs::File::create(path).map_err(csv_err)?;
            let w = std::io::BufWriter::new(file);
            Some(HistoryCsv::new(w, model.mode_count(), &names, &bridged).map_err(csv_err)?)
        }
        None => None,
    };
    let mut rows = |h: &crate::analysis::run::History, i: usize| match table.as_mut() {
        Some(t) => t.row(h, i).map_err(&csv_err),
        None => Ok(()),
    };
    let sink: Option<SampleSink<'_>> = csv.is_some().then_some(&mut rows as SampleSink<'_>);
    let (hist, div, outcome, window) = if steady {
        let opts = SteadyOptions {
            window: window.unwrap_or(steady_defaults.window),
            max_duration: total,
            ..steady_defaults
        };
        let (h, d, o) =
            run_steady_with(&mut sim, &opts, sample, sink, show).map_err(|e| e.to_string())?;
        (h, d, Some(o), Some(opts.window))
    } else {
        let opts = RunOptions {
            duration: total,
            sample_interval: sample,
            window,
        };
        let recording = Recording {
            keep: Some(keep),
            sink,
        };
        let (h, d) = run_with(&mut sim, &opts, recording, show).map_err(|e| e.to_string())?;
        (h, d, None, window)
    };
    if tty {
        eprintln!();
    }
    if let Some(t) = table.take() {
        t.finish().map_err(csv_err)?;
    }
    let mut r = summarise(&sim, &hist, div, window);
    if let Some(o) = outcome {
        r.steady_state = r.bounded && o.steady;
        r.duration_s = sim.time();
    }
    if json {
        println!("{}", to_json(&r)?);
        return Ok(());
    }
    println!(
        "model {}  U = {} m/s  simulated {:.3} s",
        r.model, r.flow_speed_m_s, r.duration_s
    );
    match &r.divergence {
        Some(d) => println!(
            "response: {} at U = {} m/s: stopped at t = {:.4} s with |w_tip|/L = {:.3} ({})",
            d.kind, r.flow_speed_m_s, d.time_s, d.tip_ratio, d.reason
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
    let shares: Vec<String> = r
        .acceleration_mode_shares
        .iter()
        .map(|s| format!("{:.1}%", 100.0 * s))
        .collect();
    println!("acceleration modal shares   {}", shares.join(" "));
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
    let m = r.march;
    if m.lattice_updates > 0 {
        println!(
            "march                       {} RK4 steps for {} lattice updates ({:.3} per update)",
            m.rk4_steps,
            m.lattice_updates,
            m.rk4_steps as f64 / m.lattice_updates as f64
        );
    }
    Ok(())
}

fn flutter(
    args: &ModelArgs,
    opts: FlutterOptions,
    mechanical: bool,
    json: bool,
    [plot, locus, csv]: [Option<PathBuf>; 3],
) -> Result<(), String> {
    check_flutter_options(&opts)?;
    let def = args.load()?;
    let model = build(&def)?;
    let structure = if mechanical {
        LinearStructure::from_modes(
            model.modes(),
            def.modes.damping,
            def.simulation.max_time_step,
        )
        .map(|s| s.stiffened(model.linear_stiffness_factor()))
    } else {
        LinearStructure::from_coupled(&model)
    }
    .map_err(|e| e.to_string())?;
    let r = flutter_analysis(&structure, model.aero(), &opts).map_err(|e| e.to_string())?;
    if let Some(p) = &plot {
        plot_report(&r, p, (900, 800)).map_err(|e| format!("--plot {}: {e}", p.display()))?;
    }
    if let Some(p) = &locus {
        plot_root_locus(&r, p, (900, 700)).map_err(|e| format!("--locus {}: {e}", p.display()))?;
    }
    if let Some(p) = &csv {
        let head = [
            "branch",
            "mode",
            "speed_m_s",
            "real_per_s",
            "frequency_hz",
            "damping_ratio",
        ]
        .map(String::from);
        let rows = r.branches.iter().enumerate().flat_map(|(k, b)| {
            b.points.iter().map(move |pt| {
                vec![
                    (k + 1).to_string(),
                    (b.mode + 1).to_string(),
                    pt.speed_m_s.to_string(),
                    format!("{:.9e}", pt.real_per_s),
                    format!("{:.9e}", pt.frequency_hz),
                    format!("{:.9e}", pt.damping_ratio),
                ]
            })
        });
        let text = csv_table(&head, rows)?;
        std::fs::write(p, text).map_err(|e| format!("--csv {}: {e}", p.display()))?;
    }
    if json {
        let mut v = serde_json::to_value(&r).map_err(|e| format!("JSON output: {e}"))?;
        v["model"] = serde_json::Value::from(def.name.clone());
        v["circuits"] = serde_json::Value::from(!mechanical);
        println!("{}", to_json(&v)?);
        return Ok(());
    }
    let lat = &def.aero;
    println!(
        "model {}  {} modes, {} electric states{}  lattice {} x {} rings + {} wake rows{}",
        def.name,
        structure.n_modes,
        structure.states() - 2 * structure.n_modes,
        if mechanical { " (--mechanical)" } else { "" },
        lat.chordwise,
        lat.spanwise,
        lat.wake_rows,
        if lat.two_dimensional { " (2-D)" } else { "" }
    );
    match (
        r.flutter_speed_m_s,
        r.flutter_frequency_hz,
        r.critical_branch,
    ) {
        (Some(u), Some(f), Some(b)) => println!(
            "flutter speed      {u:.3} m/s\nflutter frequency  {f:.3} Hz  (branch {})",
            b + 1
        ),
        _ => println!("no flutter between {} and {} m/s", opts.u_min, opts.u_max),
    }
    for c in &r.crossings {
        println!(
            "  branch {} crosses Re s = 0 at {:.3} m/s, {:.3} Hz ({})",
            c.branch + 1,
            c.speed_m_s,
            c.frequency_hz,
            if c.destabilising {
                "destabilising"
            } else {
                "restabilising"
            }
        );
    }
    println!();
    print!("{:>8}", "U (m/s)");
    for b in &r.branches {
        print!(
            " | {:>9} {:>8} {:>8}",
            format!("Re s{}", b.mode + 1),
            format!("zeta{}", b.mode + 1),
            format!("f{} (Hz)", b.mode + 1)
        );
    }
    println!();
    let npts = r.branches.first().map_or(0, |b| b.points.len());
    for k in 0..npts {
        print!("{:>8.2}", r.branches[0].points[k].speed_m_s);
        for b in &r.branches {
            let p = &b.points[k];
            print!(
                " | {:>9.4} {:>8.5} {:>8.3}",
                p.real_per_s, p.damping_ratio, p.frequency_hz
            );
        }
        println!();
    }
    Ok(())
}

/// The flutter options in their ranges (see the option help), before any model is built.
fn check_flutter_options(o: &FlutterOptions) -> Result<(), String> {
    limits::FLUTTER_SPEED.check("--u-min", o.u_min)?;
    limits::SPEED.check("--u-max", o.u_max)?;
    if o.u_max <= o.u_min {
        return Err(format!(
            "--u-max {}: expected a speed above --u-min {} m/s",
            num(o.u_max),
            num(o.u_min)
        ));
    }
    if !(o.u_step.is_finite() && o.u_step > 0.0) {
        return Err(format!(
            "--u-step {}: expected a speed step above 0 m/s",
            num(o.u_step)
        ));
    }
    let count = ((o.u_max - o.u_min) / o.u_step).round().max(1.0) + 1.0;
    if count > MAX_FLUTTER_SPEEDS as f64 {
        return Err(format!(
            "--u-step {}: {} to {} m/s is {} speeds, expected at most {MAX_FLUTTER_SPEEDS}",
            num(o.u_step),
            num(o.u_min),
            num(o.u_max),
            limits::count(count)
        ));
    }
    limits::FLUTTER_TOLERANCE.check("--tolerance", o.tolerance)?;
    Ok(())
}

/// Parse START:STOP:STEP (m/s) and check it: START < STOP, each 0 or 0.001 to 100, STEP above
/// 0, at most [`limits::MAX_SWEEP_POINTS`] speeds.
fn parse_range(text: &str) -> Result<(f64, f64, f64), String> {
    let parts: Vec<&str> = text.split(':').collect();
    let bad = |why: &str| format!("--u {text}: {why}");
    if parts.len() != 3 {
        return Err(bad("expected START:STOP:STEP in m/s, e.g. 18:26:1"));
    }
    let mut v = [0.0; 3];
    for (x, p) in v.iter_mut().zip(&parts) {
        *x = p
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| bad(&format!("'{}' is not a finite number", p.trim())))?;
    }
    let [start, stop, step] = v.map(|x| x + 0.0); // −0 as 0
    for (name, x) in [("START", start), ("STOP", stop)] {
        if !limits::SPEED.contains(x) {
            return Err(bad(&format!(
                "{name} {}: expected {}",
                num(x),
                limits::SPEED.expected()
            )));
        }
    }
    if stop <= start {
        return Err(bad("expected START < STOP"));
    }
    if step <= 0.0 {
        return Err(bad("expected STEP above 0 m/s"));
    }
    let count = ((stop - start) / step).ceil() + 1.0;
    if count > limits::MAX_SWEEP_POINTS as f64 {
        return Err(bad(&format!(
            "{} speeds, expected at most {}",
            limits::count(count),
            limits::MAX_SWEEP_POINTS
        )));
    }
    Ok((start, stop, step))
}

#[allow(clippy::too_many_arguments)]
fn sweep(
    args: &ModelArgs,
    u: &str,
    up_down: bool,
    duration_per_point: f64,
    window: f64,
    tolerance: f64,
    sample: Option<f64>,
    seed: f64,
    json: bool,
    csv: Option<PathBuf>,
    plot: Option<PathBuf>,
) -> Result<(), String> {
    let (start, stop, step) = parse_range(u)?;
    limits::TIME.check("--duration-per-point", duration_per_point)?;
    limits::TIME.check("--window", window)?;
    limits::RELATIVE_TOLERANCE.check("--tolerance", tolerance)?;
    let sample = limits::SAMPLE.check_opt("--sample", sample)?;
    limits::SEED.check("--seed", seed)?;
    let point_window = window.min(duration_per_point);
    if let Some(dt) = sample
        && dt > point_window
    {
        return Err(format!(
            "--sample {}: expected at most the window of {} s",
            num(dt),
            num(point_window)
        ));
    }
    let opts = SweepOptions {
        start,
        stop,
        step,
        up_down,
        duration_per_point,
        window,
        tolerance,
        sample_interval: sample,
        seed,
    };
    // validate the range before building the model
    let points = crate::analysis::sweep::speed_grid(start, stop, step)
        .map_err(|e| format!("--u {u}: {e}"))?
        .len();
    let mut def = args.load()?;
    def.flow.speed = start;
    let legs = if up_down { 2.0 } else { 1.0 };
    limits::check_run(
        &def,
        "--duration-per-point",
        duration_per_point,
        sample,
        (
            3.0 * point_window,
            &if window > duration_per_point {
                format!(
                    "--window {} s (cut to --duration-per-point {} s)",
                    num(window),
                    num(duration_per_point)
                )
            } else {
                format!("--window {} s", num(window))
            },
        ),
    )?;
    limits::check_steps(
        &def,
        legs * points as f64 * duration_per_point,
        stop,
        &format!(
            "--u {u} ({points} speeds{}) with --duration-per-point {} s",
            if up_down { ", up and down" } else { "" },
            num(duration_per_point)
        ),
    )?;
    let model = Arc::new(build(&def)?);
    let mut sim = Simulator::new(model.clone(), PortMode::Voltage).map_err(|e| e.to_string())?;
    let tty = std::io::stderr().is_terminal();
    let r = crate::analysis::sweep::sweep(&mut sim, &opts, |i, n, u, f| {
        if tty {
            eprint!(
                "\rsweep point {}/{}  U = {:>7.3} m/s  {:>5.1} %   ",
                i + 1,
                n,
                u,
                100.0 * f
            );
        }
    })
    .map_err(|e| e.to_string())?;
    if tty {
        eprintln!();
    }
    if let Some(path) = &csv {
        let file =
            std::fs::File::create(path).map_err(|e| format!("--csv {}: {e}", path.display()))?;
        let mut w = std::io::BufWriter::new(file);
        crate::analysis::sweep::write_csv(&r, &mut w)
            .map_err(|e| format!("--csv {}: {e}", path.display()))?;
    }
    if let Some(p) = &plot {
        crate::analysis::sweep::plot(&r, p, (900, 800))
            .map_err(|e| format!("--plot {}: {e}", p.display()))?;
    }
    if json {
        println!("{}", to_json(&r)?);
        return Ok(());
    }
    print_sweep(&r);
    Ok(())
}

fn print_sweep(r: &SweepReport) {
    println!(
        "model {}  sweep {}:{}:{} m/s{}",
        r.model,
        r.options.start,
        r.options.stop,
        r.options.step,
        if r.options.up_down {
            " up and down"
        } else {
            ""
        }
    );
    // the port with the largest voltage anywhere, shown in the table; all ports in --json/--csv
    let best = r
        .points
        .iter()
        .filter(|p| p.bounded)
        .flat_map(|p| p.ports.iter().enumerate())
        .max_by(|a, b| a.1.voltage_amplitude_v.total_cmp(&b.1.voltage_amplitude_v))
        .map(|(k, _)| k);
    let pname = best
        .and_then(|k| r.points.first().map(|p| p.ports[k].name.clone()))
        .unwrap_or_default();
    println!(
        "{:>5} {:>8} {:>11} {:>9} {:>9} {:>12} {:>12} {:>12}  {}",
        "leg",
        "U (m/s)",
        "w/L",
        "f (Hz)",
        "a (g)",
        "V ampl (V)",
        "P total (W)",
        "t (s)",
        if pname.is_empty() {
            String::new()
        } else {
            format!("(V of port {pname})")
        }
    );
    for p in &r.points {
        if let Some(d) = &p.divergence {
            println!(
                "{:>5} {:>8.3}  {} at U = {} m/s: |w_tip|/L = {:.3} at t = {:.3} s ({})",
                p.direction.as_str(),
                p.speed_m_s,
                d.kind,
                p.speed_m_s,
                d.tip_ratio,
                d.time_s,
                d.reason
            );
            continue;
        }
        let v = best.map_or(0.0, |k| p.ports[k].voltage_amplitude_v);
        let ptot: f64 = p.ports.iter().map(|q| q.mean_power_w).sum();
        println!(
            "{:>5} {:>8.3} {:>11.5} {:>9.4} {:>9.4} {:>12.5} {:>12.4e} {:>12.2}{}",
            p.direction.as_str(),
            p.speed_m_s,
            p.tip_amplitude_over_length,
            p.lco_frequency_hz,
            p.tip_acceleration_amplitude_g,
            v,
            ptot,
            p.simulated_s,
            if p.steady_state { "" } else { "  (not steady)" }
        );
    }
    if !r.skipped_speeds_m_s.is_empty() {
        let s: Vec<String> = r
            .skipped_speeds_m_s
            .iter()
            .map(|u| format!("{u}"))
            .collect();
        println!(
            "not marched (upward leg stopped at the divergence): U = {} m/s",
            s.join(", ")
        );
    }
}
