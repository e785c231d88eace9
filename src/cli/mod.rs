//! The `piezoflag` command line.

pub mod export;
pub mod hysteresis;

use crate::analysis::flutter::{
    FlutterOptions, LinearStructure, flutter_analysis, plot_report, plot_root_locus,
};
use crate::analysis::run::{RunOptions, SteadyOptions, run, run_steady, summarise, write_csv};
use crate::analysis::sweep::{SweepOptions, SweepReport};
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
--set shaker.amplitude=4 --set shaker.frequency=8.6 --csv run.csv\n  piezoflag simulate --u 23 --duration 10 --json\n  \
piezoflag simulate --u 23 --steady --set structure.kinematics=cubic --set nonlinear.inertia=off"
    )]
    Simulate {
        #[command(flatten)]
        model: ModelArgs,
        /// Simulated duration, s (default 10); with --steady the longest duration (default 60).
        #[arg(long)]
        duration: Option<f64>,
        /// Detect the steady state: march in windows of --window seconds (default 3) until the
        /// tip amplitude changes by less than 1 % between windows (or the flag is at rest,
        /// w/L < 1e-5), up to --duration; the summary analyses the last window.
        #[arg(long)]
        steady: bool,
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
        /// Lowest speed, m/s.
        #[arg(long, default_value_t = 2.0)]
        u_min: f64,
        /// Highest speed, m/s.
        #[arg(long, default_value_t = 40.0)]
        u_max: f64,
        /// Speed step of the branch tracking, m/s.
        #[arg(long, default_value_t = 0.5)]
        u_step: f64,
        /// Width of the final bisection bracket of the flutter speed, m/s.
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
        /// Speeds START:STOP:STEP, m/s.
        #[arg(long, value_name = "START:STOP:STEP")]
        u: String,
        /// After the upward leg, sweep back down (hysteresis).
        #[arg(long)]
        up_down: bool,
        /// Longest simulated time per speed, s.
        #[arg(long, default_value_t = 20.0)]
        duration_per_point: f64,
        /// Steady-state window, s: a point ends when its amplitude changes by less than
        /// --tolerance between windows.
        #[arg(long, default_value_t = 2.0)]
        window: f64,
        /// Relative amplitude change between windows that counts as steady.
        #[arg(long, default_value_t = 0.01)]
        tolerance: f64,
        /// Sampling interval of histories, s.
        #[arg(long)]
        sample: Option<f64>,
        /// After a point that ended at rest, add SEED·L to q₁ before the next point (w/L; 0: off).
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
        } => simulate(&model, duration, steady, u, sample, window, csv, json),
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

#[allow(clippy::too_many_arguments)]
fn simulate(
    args: &ModelArgs,
    duration: Option<f64>,
    steady: bool,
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
    let tty = std::io::stderr().is_terminal();
    let show = |f: f64| {
        if tty {
            eprint!("\rsimulating {:>5.1} %", 100.0 * f);
        }
    };
    for (name, v) in [("--duration", duration), ("--window", window)] {
        if let Some(v) = v
            && !(v.is_finite() && v > 0.0)
        {
            return Err(format!("{name} {v}: expected a finite time > 0 s"));
        }
    }
    let (hist, div, outcome, window) = if steady {
        let opts = SteadyOptions {
            window: window.unwrap_or(SteadyOptions::default().window),
            max_duration: duration.unwrap_or(SteadyOptions::default().max_duration),
            ..SteadyOptions::default()
        };
        let (h, d, o) = run_steady(&mut sim, &opts, sample, show).map_err(|e| e.to_string())?;
        (h, d, Some(o), Some(opts.window))
    } else {
        let opts = RunOptions {
            duration: duration.unwrap_or(10.0),
            sample_interval: sample,
            window,
        };
        let (h, d) = run(&mut sim, &opts, show).map_err(|e| e.to_string())?;
        (h, d, None, window)
    };
    if tty {
        eprintln!();
    }
    if let Some(path) = &csv {
        let names: Vec<String> = model.ports().iter().map(|p| p.name.clone()).collect();
        let bridged: Vec<bool> = model.ports().iter().map(|p| p.bridge.is_some()).collect();
        let file =
            std::fs::File::create(path).map_err(|e| format!("--csv {}: {e}", path.display()))?;
        let mut w = std::io::BufWriter::new(file);
        write_csv(&hist, &names, &bridged, &mut w)
            .map_err(|e| format!("--csv {}: {e}", path.display()))?;
    }
    let mut r = summarise(&sim, &hist, div, window);
    if let Some(o) = outcome {
        r.steady_state = r.bounded && o.steady;
        r.duration_s = sim.time();
    }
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
    Ok(())
}

fn flutter(
    args: &ModelArgs,
    opts: FlutterOptions,
    mechanical: bool,
    json: bool,
    [plot, locus, csv]: [Option<PathBuf>; 3],
) -> Result<(), String> {
    let def = args.load()?;
    let model = build(&def)?;
    let structure = if mechanical {
        LinearStructure::from_modes(
            model.modes(),
            def.modes.damping,
            def.simulation.max_time_step,
        )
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
        let mut text =
            String::from("branch,mode,speed_m_s,real_per_s,frequency_hz,damping_ratio\n");
        for (k, b) in r.branches.iter().enumerate() {
            for pt in &b.points {
                text.push_str(&format!(
                    "{},{},{},{:.9e},{:.9e},{:.9e}\n",
                    k + 1,
                    b.mode + 1,
                    pt.speed_m_s,
                    pt.real_per_s,
                    pt.frequency_hz,
                    pt.damping_ratio
                ));
            }
        }
        std::fs::write(p, text).map_err(|e| format!("--csv {}: {e}", p.display()))?;
    }
    if json {
        let mut v = serde_json::to_value(&r).unwrap();
        v["model"] = serde_json::Value::from(def.name.clone());
        v["circuits"] = serde_json::Value::from(!mechanical);
        println!("{}", serde_json::to_string_pretty(&v).unwrap());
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

/// Parse START:STOP:STEP.
fn parse_range(text: &str) -> Result<(f64, f64, f64), String> {
    let parts: Vec<&str> = text.split(':').collect();
    let bad = || format!("--u {text}: expected START:STOP:STEP in m/s, e.g. 18:26:1");
    if parts.len() != 3 {
        return Err(bad());
    }
    let v: Vec<f64> = parts
        .iter()
        .map(|p| p.trim().parse::<f64>().map_err(|_| bad()))
        .collect::<Result<_, _>>()?;
    Ok((v[0], v[1], v[2]))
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
    crate::analysis::sweep::speed_grid(start, stop, step).map_err(|e| format!("--u {u}: {e}"))?;
    let mut def = args.load()?;
    def.flow.speed = start;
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
        println!("{}", serde_json::to_string_pretty(&r).unwrap());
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
