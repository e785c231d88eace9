//! `piezoflag study …`: the harvesting study of the paper, each study one command writing a
//! CSV table, a JSON file and a PNG (see [`crate::analysis::study`]). DC numbers come from the
//! built-in Shockley-diode bridge (the circuit of the ngspice co-simulation
//! `examples/ngspice_bridge.py`), unless `--no-dc`.
//!
//! Flutter damping/frequency versus U and LCO versus U (up and down) are the `flutter` and
//! `sweep` commands, not repeated here.

use super::limits::{self, Range, num};
use super::{ModelArgs, csv_table, to_json};
use crate::analysis::study::{
    DcOptions, ForcedOptions, ForcedRow, LoadSweep, PowerRow, Timing, forced_sweep, load_sweep,
    power_vs_speed, spaced,
};
use crate::plot::{Legend, Panel, Series, figure};
use crate::spec::ModelDefinition;
use crate::system::CoupledModel;
use clap::{Args, Subcommand};
use std::path::{Path, PathBuf};

/// The study subcommands.
#[derive(Debug, Subcommand)]
pub enum StudyCommand {
    /// Forced vibration (still air, the model's shaker): tip amplitude w/L, tip acceleration,
    /// a port's AC voltage and power versus the shaker force F₀, with and without coupling.
    #[command(
        after_help = "Example (the paper's Figs. 5 and 10, film #4 on 430 kΩ):\n  piezoflag study forced examples/partly_covered.toml --forces 0.4:14.4:8 --port film4 -o study/forced"
    )]
    Forced {
        #[command(flatten)]
        model: ModelArgs,
        /// Forces F₀ in N, each 0 to 1000: LO:HI:N (N evenly spaced values, 1 to 1000) or a
        /// comma list of at most 1000.
        #[arg(long, default_value = "0.4:14.4:8")]
        forces: String,
        /// Port whose voltage and power are reported; it needs a resistor load. Default: of the
        /// ports with a resistor load, the one most strongly coupled to the linear forced
        /// response at the shaker's frequency Ω and position x_f, the largest
        /// |Σᵢ χᵢ φᵢ(x_f) / (Mᵢ (ωᵢ² − Ω² + 2iζωᵢΩ))| over the modes i (χᵢ the port's modal
        /// coupling, φᵢ, Mᵢ, ωᵢ the mode shapes, generalised masses and natural frequencies, ζ
        /// modes.damping); the first such port on a tie.
        #[arg(long)]
        port: Option<String>,
        /// Skip the runs without electric coupling.
        #[arg(long)]
        coupled_only: bool,
        #[command(flatten)]
        dc: DcArgs,
        #[command(flatten)]
        out: OutArgs,
    },
    /// Power versus flow speed U per port and in total, share of the best port, reference
    /// power V_AC²/R beside the mean power.
    #[command(
        after_help = "Examples:\n  piezoflag study power examples/partly_covered.toml --speeds 22:30:9 -o study/power\n  piezoflag study power examples/partly_covered.toml --speeds 22:30:9 --set structure.kinematics=cubic --set nonlinear.inertia=off -o study/power_cubic\n(the cubic model has bounded LCOs only with its axial inertia off; see docs/model.md)"
    )]
    Power {
        #[command(flatten)]
        model: ModelArgs,
        /// Flow speeds in m/s, each 0 to 100: LO:HI:N (N evenly spaced values, 1 to 1000) or a
        /// comma list of at most 1000.
        #[arg(long, default_value = "22:30:9")]
        speeds: String,
        #[command(flatten)]
        dc: DcArgs,
        #[command(flatten)]
        out: OutArgs,
    },
    /// Load-resistance sweep of one port at fixed conditions: power versus R, optimum marked,
    /// compared with R_opt ≈ 1/(ωC).
    #[command(
        after_help = "Example:\n  piezoflag study load examples/partly_covered.toml --port film8 --u 23 --resistances 1e5:1e8:16 -o study/load"
    )]
    Load {
        #[command(flatten)]
        model: ModelArgs,
        /// Port to sweep (required).
        #[arg(long)]
        port: String,
        /// Flow speed U, m/s, 0 to 100 (default: the model's flow.speed; use
        /// --set shaker.amplitude=… for a forced run).
        #[arg(long)]
        u: Option<f64>,
        /// Resistances in Ω, each 1 to 1e12: LO:HI:N (N geometric values, 3 to 1000) or a comma
        /// list of 3 to 1000.
        #[arg(long, default_value = "1e5:1e8:16")]
        resistances: String,
        #[command(flatten)]
        out: OutArgs,
    },
    /// LCO onset and drop-out speeds (up-and-down sweeps) versus a planeity defect's size.
    Hysteresis(super::hysteresis::HysteresisArgs),
}

/// The diode-bridge (DC) runs: each point again with the port's resistor R replaced by the
/// built-in bridge of four DF04S-like Shockley diodes charging C₀ across the same R.
#[derive(Debug, Args)]
pub struct DcArgs {
    /// Skip the DC runs through the diode bridge.
    #[arg(long)]
    no_dc: bool,
    /// Storage capacitance C₀ of the bridge, F, 1e-9 to 1.
    #[arg(long, default_value_t = 22e-6)]
    c0: f64,
    /// Length of a DC run in time constants R·C₀ (C₀ charges to 1 − e^−N of its final value),
    /// above 0 and at most 100; the run, N·R·C₀ of the largest R, may take at most 1e5 s.
    #[arg(long, default_value_t = 6.0)]
    dc_settle: f64,
    /// Averaging window of the DC voltage at the end of a DC run, s, above 0 and at most 1e5.
    #[arg(long, default_value_t = 1.0)]
    dc_window: f64,
}

impl DcArgs {
    /// The DC options in their ranges, `None` with --no-dc. `resistance`: the largest load
    /// resistance of the DC runs (Ω), which sets their length.
    fn options(
        &self,
        def: &ModelDefinition,
        resistance: Option<f64>,
    ) -> Result<Option<DcOptions>, String> {
        if self.no_dc {
            return Ok(None);
        }
        limits::CAPACITANCE.check("--c0", self.c0)?;
        limits::SETTLE.check("--dc-settle", self.dc_settle)?;
        limits::TIME.check("--dc-window", self.dc_window)?;
        let Some(r) = resistance else {
            return Ok(None); // no resistor port: no DC run
        };
        let duration = (self.dc_settle * r * self.c0).max(self.dc_window);
        let what = format!(
            "--dc-settle {} with --c0 {} F and R = {} Ω",
            num(self.dc_settle),
            num(self.c0),
            num(r)
        );
        if !limits::TIME.contains(duration) {
            return Err(format!(
                "{what}: a DC run of {} s, expected at most {} s (lower --c0 or --dc-settle, or \
--no-dc)",
                num(duration),
                num(limits::TIME.hi)
            ));
        }
        limits::check_run(
            def,
            &what,
            duration,
            None,
            (
                2.0 * self.dc_window,
                &format!("--dc-window {} s", num(self.dc_window)),
            ),
        )?;
        limits::check_steps(def, duration, def.flow.speed, &what)?;
        Ok(Some(DcOptions {
            capacitance: self.c0,
            settle: self.dc_settle,
            window: self.dc_window,
        }))
    }
}

/// Output and timing options of a study.
#[derive(Debug, Args)]
pub struct OutArgs {
    /// Output prefix: writes PREFIX.csv, PREFIX.json and PREFIX.png (required).
    #[arg(short, long)]
    output: PathBuf,
    /// Simulated time per point, s, above 0 and at most 1e5.
    #[arg(long, default_value_t = 12.0)]
    duration: f64,
    /// Steady-state window at the end of each run, s, above 0 and at most --duration (default
    /// 40 % of the duration).
    #[arg(long)]
    window: Option<f64>,
}

impl OutArgs {
    /// The timing in its ranges, for `points` runs of `def` at flow speeds up to `speed`.
    fn timing(&self, def: &ModelDefinition, points: usize, speed: f64) -> Result<Timing, String> {
        limits::TIME.check("--duration", self.duration)?;
        let window = limits::TIME.check_opt("--window", self.window)?;
        if let Some(w) = window
            && w > self.duration
        {
            return Err(format!(
                "--window {}: expected at most --duration {} s",
                num(w),
                num(self.duration)
            ));
        }
        let keep = match window {
            Some(w) => (2.0 * w, format!("--window {} s", num(w))),
            None => (
                0.8 * self.duration,
                format!("--duration {} s (window 40 % of it)", num(self.duration)),
            ),
        };
        limits::check_run(def, "--duration", self.duration, None, (keep.0, &keep.1))?;
        limits::check_steps(
            def,
            points as f64 * self.duration,
            speed,
            &format!("{points} runs of --duration {} s", num(self.duration)),
        )?;
        Ok(Timing {
            duration: self.duration,
            window,
        })
    }
    fn path(&self, ext: &str) -> PathBuf {
        let mut s = self.output.as_os_str().to_owned();
        s.push(format!(".{ext}"));
        PathBuf::from(s)
    }
}

/// Parse `LO:HI:N` (N values, geometric when `log`) or a comma list; `what` names the option,
/// every value must be in `range`, and the list must have `min_len` to [`limits::MAX_LIST`]
/// entries (checked before any list is allocated).
pub fn parse_values(
    what: &str,
    text: &str,
    log: bool,
    range: &Range,
    min_len: usize,
) -> Result<Vec<f64>, String> {
    let bad = |why: &str| format!("--{what} {text}: {why}");
    let num = |s: &str| {
        let v = s
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| bad(&format!("'{}' is not a finite number", s.trim())))?;
        if range.contains(v) {
            Ok(v + 0.0) // −0 as 0
        } else {
            Err(bad(&format!(
                "{} is outside the range: expected {}",
                limits::num(v),
                range.expected()
            )))
        }
    };
    let count = |n: usize| {
        if (min_len.max(1)..=limits::MAX_LIST).contains(&n) {
            Ok(())
        } else {
            Err(bad(&format!(
                "{n} values, expected {} to {}",
                min_len.max(1),
                limits::MAX_LIST
            )))
        }
    };
    let parts: Vec<&str> = text.split(':').collect();
    match parts.len() {
        1 => {
            count(text.split(',').count())?;
            text.split(',').map(num).collect()
        }
        3 => {
            let (lo, hi) = (num(parts[0])?, num(parts[1])?);
            let n: usize = parts[2]
                .trim()
                .parse()
                .ok()
                .filter(|&n| n >= 1)
                .ok_or_else(|| bad("N must be a whole number ≥ 1"))?;
            count(n)?;
            if hi < lo {
                return Err(bad("expected LO ≤ HI"));
            }
            if log && lo <= 0.0 {
                return Err(bad("a geometric range needs LO > 0"));
            }
            Ok(spaced(lo, hi, n, log))
        }
        _ => Err(bad("expected LO:HI:N or a comma list")),
    }
}

/// The resistance (Ω) of each port's built-in load, `None` when open or a bridge.
fn port_resistances(def: &ModelDefinition) -> Vec<Option<f64>> {
    def.effective_ports()
        .iter()
        .map(|p| p.load.unwrap_or(def.default_load).resistance())
        .collect()
}

/// The default port of the forced study (see the `--port` help): of the ports with a resistor
/// load, the one with the largest |Σᵢ χᵢ φᵢ(x_f) / (Mᵢ (ωᵢ² − Ω² + 2iζωᵢΩ))|, the first on a tie.
fn default_forced_port(def: &ModelDefinition) -> Result<String, String> {
    let ports = def.effective_ports();
    if ports.is_empty() {
        return Err(
            "--port: the model has no electric ports (no piezo sheets), nothing to report".into(),
        );
    }
    let rs = port_resistances(def);
    let model = CoupledModel::new(def).map_err(|e| e.to_string())?;
    let modes = model.modes();
    let phi = modes.eval(def.shaker.position).phi;
    let big_omega = 2.0 * std::f64::consts::PI * def.shaker.frequency;
    let zeta = def.modes.damping;
    let response = |k: usize| {
        let chi = model.port_modal_coupling(k);
        let (mut re, mut im) = (0.0, 0.0);
        for (i, c) in chi.iter().enumerate() {
            let w = modes.omegas[i];
            let (a, b) = (w * w - big_omega * big_omega, 2.0 * zeta * w * big_omega);
            // an undamped resonance: a vanishing denominator, floored to keep the ranking finite
            let d = (a * a + b * b)
                .max(1e-30 * w.powi(4))
                .max(f64::MIN_POSITIVE);
            let g = c * phi[i] / modes.generalized_masses[i];
            re += g * a / d;
            im -= g * b / d;
        }
        re.hypot(im)
    };
    let mut best: Option<(usize, f64)> = None;
    for k in (0..ports.len()).filter(|&k| rs[k].is_some()) {
        let x = response(k);
        if best.is_none_or(|(_, b)| x > b) {
            best = Some((k, x));
        }
    }
    best.map(|(k, _)| ports[k].name.clone()).ok_or_else(|| {
        "--port: the model has no port with a resistor load (set ports.NAME.load or \
default_load to a resistor)"
            .into()
    })
}

/// Run a study subcommand.
pub fn main(cmd: StudyCommand) -> Result<(), String> {
    match cmd {
        StudyCommand::Hysteresis(args) => super::hysteresis::run(&args),
        StudyCommand::Forced {
            model,
            forces,
            port,
            coupled_only,
            dc,
            out,
        } => {
            let forces = parse_values("forces", &forces, false, &limits::FORCE, 1)?;
            let def = model.load()?;
            let port = match port {
                Some(p) => p,
                None => {
                    let p = default_forced_port(&def)?;
                    println!(
                        "port {p} (the default: most strongly coupled to the forced response)"
                    );
                    p
                }
            };
            let runs = forces.len() * if coupled_only { 1 } else { 2 };
            let timing = out.timing(&def, runs, 0.0)?;
            let r = def
                .effective_ports()
                .iter()
                .position(|p| p.name == port)
                .and_then(|k| port_resistances(&def)[k]);
            let opts = ForcedOptions {
                forces,
                port,
                uncoupled: !coupled_only,
                timing,
                dc: dc.options(&def, r)?,
            };
            let rows = forced_sweep(&def, &opts).map_err(|e| e.to_string())?;
            write_forced(&rows, &opts.port, &out)
        }
        StudyCommand::Power {
            model,
            speeds,
            dc,
            out,
        } => {
            let u = parse_values("speeds", &speeds, false, &limits::SPEED, 1)?;
            let def = model.load()?;
            if def.effective_ports().is_empty() {
                return Err(
                    "study power: the model has no electric ports (no piezo sheets), no power \
to report"
                        .into(),
                );
            }
            let top = u.iter().copied().fold(0.0, f64::max);
            let timing = out.timing(&def, u.len(), top)?;
            let rmax = port_resistances(&def)
                .into_iter()
                .flatten()
                .reduce(f64::max);
            let dc = dc.options(&def, rmax)?;
            let rows = power_vs_speed(&def, &u, &timing, dc.as_ref()).map_err(|e| e.to_string())?;
            write_power(&rows, &out)
        }
        StudyCommand::Load {
            model,
            port,
            u,
            resistances,
            out,
        } => {
            let u = limits::SPEED.check_opt("--u", u)?;
            let r = parse_values("resistances", &resistances, true, &limits::RESISTANCE, 3)?;
            let mut def = model.load()?;
            match u {
                Some(u) => def.flow.speed = u,
                None => {
                    limits::SPEED.check("flow.speed", def.flow.speed)?;
                }
            }
            let timing = out.timing(&def, r.len(), def.flow.speed)?;
            let s = load_sweep(&def, &port, &r, &timing).map_err(|e| e.to_string())?;
            write_load(&s, &out)
        }
    }
}

fn write_file(path: &Path, text: impl AsRef<[u8]>) -> Result<(), String> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("--output {}: {e}", dir.display()))?;
    }
    std::fs::write(path, text).map_err(|e| format!("--output {}: {e}", path.display()))
}

fn series(name: &str, pts: impl Iterator<Item = (f64, f64)>) -> Series {
    Series {
        name: name.into(),
        points: pts.collect(),
    }
}

fn panel(title: &str, x: &str, y: &str, s: Vec<Series>) -> Panel {
    Panel {
        title: title.into(),
        x_label: x.into(),
        y_label: y.into(),
        series: s,
        zero_line: false,
        legend: Legend::UpperLeft,
    }
}

fn write_forced(rows: &[ForcedRow], port: &str, out: &OutArgs) -> Result<(), String> {
    let head = [
        "force_n",
        "coupled",
        "bounded",
        "tip_amplitude_over_length",
        "tip_acceleration_g",
        "frequency_hz",
        "port_voltage_amplitude_v",
        "port_voltage_rms_v",
        "port_power_w",
        "reference_power_w",
        "resistance_ohm",
        "dc_voltage_v",
        "dc_power_w",
        "dc_port_voltage_amplitude_v",
    ]
    .map(String::from);
    let table = rows.iter().map(|r| {
        let mut row = vec![
            r.force_n.to_string(),
            r.coupled.to_string(),
            r.bounded.to_string(),
            format!("{:.6e}", r.tip_amplitude_over_length),
            format!("{:.6e}", r.tip_acceleration_g),
            format!("{:.6}", r.frequency_hz),
            format!("{:.6e}", r.port_voltage_amplitude_v),
            format!("{:.6e}", r.port_voltage_rms_v),
            format!("{:.6e}", r.port_power_w),
            format!("{:.6e}", r.reference_power_w),
            r.resistance_ohm.to_string(),
        ];
        row.extend(dc_cells(r.dc.as_ref()));
        row
    });
    write_file(&out.path("csv"), csv_table(&head, table)?)?;
    write_file(&out.path("json"), to_json(&rows)?)?;
    let set = |coupled: bool, f: &dyn Fn(&ForcedRow) -> f64| {
        rows.iter()
            .filter(|r| r.coupled == coupled)
            .map(|r| (r.force_n, f(r)))
            .collect::<Vec<_>>()
    };
    let both = |f: &dyn Fn(&ForcedRow) -> f64| {
        let mut v = vec![series("coupled (resistor load)", set(true, f).into_iter())];
        let u = set(false, f);
        if !u.is_empty() {
            v.push(series("without coupling (resistor load)", u.into_iter()));
        }
        v
    };
    let x = "shaker force F0 (N)";
    let mut power = both(&|r| r.port_power_w * 1e6);
    power.push(series(
        "reference V_AC^2/R (coupled)",
        set(true, &|r| r.reference_power_w * 1e6).into_iter(),
    ));
    let dc = |f: &dyn Fn(&crate::analysis::study::DcPort) -> f64| {
        rows.iter()
            .filter_map(|r| r.dc.as_ref().map(|d| (r.force_n, f(d))))
            .collect::<Vec<_>>()
    };
    let mut voltage = both(&|r| r.port_voltage_amplitude_v);
    if rows.iter().any(|r| r.dc.is_some()) {
        power.push(series(
            "DC V_DC^2/R through the bridge",
            dc(&|d| d.dc_power_w * 1e6).into_iter(),
        ));
        voltage.push(series(
            "AC with the bridge",
            dc(&|d| d.port_voltage_amplitude_v).into_iter(),
        ));
        voltage.push(series("DC across C0", dc(&|d| d.dc_voltage_v).into_iter()));
    }
    let panels = [
        panel(
            "tip amplitude",
            x,
            "w/L",
            both(&|r| r.tip_amplitude_over_length),
        ),
        panel(
            "tip acceleration",
            x,
            "amplitude (g)",
            both(&|r| r.tip_acceleration_g),
        ),
        panel(
            &format!("{port} AC and DC voltage"),
            x,
            "voltage (V)",
            voltage,
        ),
        panel(&format!("{port} power"), x, "power (µW)", power),
    ];
    figure(
        &out.path("png"),
        Some("forced vibration"),
        &panels,
        (900, 1400),
    )
    .map_err(|e| e.to_string())?;
    println!(
        "{:>8} {:>8} {:>10} {:>10} {:>12} {:>12} {:>12} {:>10} {:>12}",
        "F0 (N)",
        "coupled",
        "w/L",
        "acc (g)",
        "V ampl (V)",
        "P (µW)",
        "Pref (µW)",
        "V_DC (V)",
        "P_DC (µW)"
    );
    for r in rows {
        let (vdc, pdc) = r.dc.as_ref().map_or(("-".into(), "-".into()), |d| {
            (
                format!("{:.5}", d.dc_voltage_v),
                format!("{:.6}", d.dc_power_w * 1e6),
            )
        });
        println!(
            "{:>8.3} {:>8} {:>10.5} {:>10.3} {:>12.5} {:>12.5} {:>12.5} {:>10} {:>12}",
            r.force_n,
            r.coupled,
            r.tip_amplitude_over_length,
            r.tip_acceleration_g,
            r.port_voltage_amplitude_v,
            r.port_power_w * 1e6,
            r.reference_power_w * 1e6,
            vdc,
            pdc
        );
    }
    wrote(out);
    Ok(())
}

/// CSV cells of a DC result: V_DC, P_DC, AC amplitude with the bridge (empty when not run).
fn dc_cells(dc: Option<&crate::analysis::study::DcPort>) -> [String; 3] {
    dc.map_or(Default::default(), |d| {
        [
            format!("{:.6e}", d.dc_voltage_v),
            format!("{:.6e}", d.dc_power_w),
            format!("{:.6e}", d.port_voltage_amplitude_v),
        ]
    })
}

fn wrote(out: &OutArgs) {
    println!(
        "wrote {}, {}, {}",
        out.path("csv").display(),
        out.path("json").display(),
        out.path("png").display()
    );
}

fn write_power(rows: &[PowerRow], out: &OutArgs) -> Result<(), String> {
    let names: Vec<&str> = rows
        .first()
        .map_or(&[][..], |r| &r.ports[..])
        .iter()
        .map(|p| p.name.as_str())
        .collect();
    let mut head: Vec<String> = [
        "speed_m_s",
        "bounded",
        "tip_amplitude_over_length",
        "frequency_hz",
    ]
    .map(String::from)
    .to_vec();
    for n in &names {
        for field in [
            "voltage_amplitude_v",
            "power_w",
            "reference_power_w",
            "dc_voltage_v",
            "dc_power_w",
            "dc_port_voltage_amplitude_v",
        ] {
            head.push(format!("{n}_{field}"));
        }
    }
    head.extend(
        [
            "total_power_w",
            "total_reference_power_w",
            "best_port",
            "best_share",
            "dc_bounded",
            "total_dc_power_w",
            "best_dc_port",
            "best_dc_share",
        ]
        .map(String::from),
    );
    let table = rows.iter().map(|r| {
        let mut row = vec![
            r.speed_m_s.to_string(),
            r.bounded.to_string(),
            format!("{:.6e}", r.tip_amplitude_over_length),
            format!("{:.6}", r.frequency_hz),
        ];
        for p in &r.ports {
            row.extend([
                format!("{:.6e}", p.voltage_amplitude_v),
                format!("{:.6e}", p.power_w),
                format!("{:.6e}", p.reference_power_w),
            ]);
            row.extend(dc_cells(p.dc.as_ref()));
        }
        row.extend([
            format!("{:.6e}", r.total_power_w),
            format!("{:.6e}", r.total_reference_power_w),
            r.best_port.clone(),
            format!("{:.5}", r.best_share),
        ]);
        row.extend(r.dc.as_ref().map_or(Default::default(), |d| {
            [
                d.bounded.to_string(),
                format!("{:.6e}", d.total_dc_power_w),
                d.best_port.clone(),
                format!("{:.5}", d.best_share),
            ]
        }));
        row
    });
    write_file(&out.path("csv"), csv_table(&head, table)?)?;
    write_file(&out.path("json"), to_json(&rows)?)?;
    let bounded: Vec<&PowerRow> = rows.iter().filter(|r| r.bounded).collect();
    if bounded.is_empty() {
        return Err(format!(
            "--speeds: no run stayed bounded ({} speeds) (tables written, no plot); the cubic \
model (structure.kinematics = cubic) has bounded LCOs only with --set nonlinear.inertia=off, see docs/model.md",
            rows.len()
        ));
    }
    let x = "flow speed U (m/s)";
    let mut per: Vec<Series> = names
        .iter()
        .enumerate()
        .map(|(k, n)| {
            series(
                n,
                bounded
                    .iter()
                    .map(|r| (r.speed_m_s, r.ports[k].power_w * 1e6)),
            )
        })
        .collect();
    per.push(series(
        "total",
        bounded.iter().map(|r| (r.speed_m_s, r.total_power_w * 1e6)),
    ));
    let mut totals = vec![
        series(
            "mean power (resistors)",
            bounded.iter().map(|r| (r.speed_m_s, r.total_power_w * 1e6)),
        ),
        series(
            "reference V_AC^2/R",
            bounded
                .iter()
                .map(|r| (r.speed_m_s, r.total_reference_power_w * 1e6)),
        ),
    ];
    let mut shares = vec![series(
        "best port / total (resistors)",
        bounded.iter().map(|r| (r.speed_m_s, r.best_share)),
    )];
    // DC runs: only speeds whose resistor and bridge runs both stayed bounded
    let dc_rows: Vec<&PowerRow> = bounded
        .iter()
        .copied()
        .filter(|r| r.dc.as_ref().is_some_and(|d| d.bounded))
        .collect();
    let mut panels = vec![panel(
        "mean power per port and total (resistor loads, bounded runs)",
        x,
        "power (µW)",
        per,
    )];
    if !dc_rows.is_empty() {
        let mut per_dc: Vec<Series> = names
            .iter()
            .enumerate()
            .filter(|&(k, _)| dc_rows[0].ports[k].dc.is_some())
            .map(|(k, n)| {
                series(
                    n,
                    dc_rows.iter().map(|r| {
                        (
                            r.speed_m_s,
                            r.ports[k].dc.map_or(0.0, |d| d.dc_power_w) * 1e6,
                        )
                    }),
                )
            })
            .collect();
        let total_dc = |r: &&PowerRow| r.dc.as_ref().map_or(0.0, |d| d.total_dc_power_w) * 1e6;
        per_dc.push(series(
            "total",
            dc_rows.iter().map(|r| (r.speed_m_s, total_dc(r))),
        ));
        panels.push(panel(
            "DC power V_DC^2/R per port and total (each port on its own diode bridge)",
            x,
            "power (µW)",
            per_dc,
        ));
        totals.push(series(
            "DC through the bridges",
            dc_rows.iter().map(|r| (r.speed_m_s, total_dc(r))),
        ));
        shares.push(series(
            "best port / total (DC)",
            dc_rows
                .iter()
                .map(|r| (r.speed_m_s, r.dc.as_ref().map_or(0.0, |d| d.best_share))),
        ));
    }
    panels.push(panel(
        "total: mean, reference V_AC^2/R and DC power",
        x,
        "power (µW)",
        totals,
    ));
    panels.push(panel("share of the best port", x, "share", shares));
    let height = 300 * panels.len() as u32 + 100;
    figure(
        &out.path("png"),
        Some("power versus flow speed"),
        &panels,
        (900, height),
    )
    .map_err(|e| e.to_string())?;
    println!(
        "{:>8} {:>8} {:>10} {:>12} {:>12} {:>10} {:>7} {:>12} {:>10} {:>7}",
        "U (m/s)",
        "bounded",
        "w/L",
        "P tot (µW)",
        "Pref (µW)",
        "best",
        "share",
        "P_DC (µW)",
        "best DC",
        "share"
    );
    for r in rows {
        let (pdc, best, share) =
            r.dc.as_ref()
                .map_or(("-".into(), "-".into(), "-".into()), |d| {
                    (
                        format!("{:.5}", d.total_dc_power_w * 1e6),
                        d.best_port.clone(),
                        format!("{:.3}", d.best_share),
                    )
                });
        println!(
            "{:>8.2} {:>8} {:>10.5} {:>12.5} {:>12.5} {:>10} {:>7.3} {:>12} {:>10} {:>7}",
            r.speed_m_s,
            r.bounded,
            r.tip_amplitude_over_length,
            r.total_power_w * 1e6,
            r.total_reference_power_w * 1e6,
            r.best_port,
            r.best_share,
            pdc,
            best,
            share
        );
    }
    wrote(out);
    Ok(())
}

fn write_load(s: &LoadSweep, out: &OutArgs) -> Result<(), String> {
    let head = [
        "resistance_ohm",
        "voltage_amplitude_v",
        "voltage_rms_v",
        "power_w",
        "frequency_hz",
        "bounded",
    ]
    .map(String::from);
    let table = s.points.iter().map(|p| {
        vec![
            format!("{:.6e}", p.resistance_ohm),
            format!("{:.6e}", p.voltage_amplitude_v),
            format!("{:.6e}", p.voltage_rms_v),
            format!("{:.6e}", p.power_w),
            format!("{:.6}", p.frequency_hz),
            p.bounded.to_string(),
        ]
    });
    write_file(&out.path("csv"), csv_table(&head, table)?)?;
    write_file(&out.path("json"), to_json(s)?)?;
    let pmax = s.optimum_power_w * 1e6;
    let vline =
        |name: &str, r: f64| series(name, [(r.log10(), 0.0), (r.log10(), pmax)].into_iter());
    let panels = [panel(
        &format!(
            "{} at U = {} m/s: power vs load resistance",
            s.port, s.speed_m_s
        ),
        "log10 R (Ω)",
        "mean power (µW)",
        vec![
            series(
                "simulated",
                s.points
                    .iter()
                    .map(|p| (p.resistance_ohm.log10(), p.power_w * 1e6)),
            ),
            vline(
                &format!("optimum {:.4e} Ω", s.optimum_resistance_ohm),
                s.optimum_resistance_ohm,
            ),
            vline(
                &format!("1/(ωC) = {:.4e} Ω", s.theory_resistance_ohm),
                s.theory_resistance_ohm,
            ),
        ],
    )];
    figure(&out.path("png"), None, &panels, (900, 600)).map_err(|e| e.to_string())?;
    println!("{:>14} {:>12} {:>12}", "R (Ω)", "V ampl (V)", "P (µW)");
    for p in &s.points {
        println!(
            "{:>14.4e} {:>12.5} {:>12.6}",
            p.resistance_ohm,
            p.voltage_amplitude_v,
            p.power_w * 1e6
        );
    }
    println!(
        "optimum R = {:.4e} Ω (P = {:.5} µW at {:.4} Hz); 1/(ωC) = {:.4e} Ω with C = {:.4} nF; \
difference {:+.2} %",
        s.optimum_resistance_ohm,
        pmax,
        s.optimum_frequency_hz,
        s.theory_resistance_ohm,
        s.capacitance_f * 1e9,
        100.0 * s.relative_difference
    );
    wrote(out);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::parse_values;
    use crate::cli::limits::{FORCE, RESISTANCE};

    #[test]
    fn value_lists() {
        let f = |t: &str| parse_values("f", t, false, &FORCE, 1);
        assert_eq!(f("1,2.5").unwrap(), vec![1.0, 2.5]);
        assert_eq!(f("0:1:3").unwrap(), vec![0.0, 0.5, 1.0]);
        let e = parse_values("forces", "1:x:3", false, &FORCE, 1).unwrap_err();
        assert_eq!(e, "--forces 1:x:3: 'x' is not a finite number");
        let r = |t: &str| parse_values("r", t, true, &RESISTANCE, 3);
        assert!(r("0:10:3").unwrap_err().contains("[1, 1e12] Ω"));
        assert!(r("1:2:0").unwrap_err().contains("N must"));
        assert!(
            r("1:2:2")
                .unwrap_err()
                .contains("2 values, expected 3 to 1000")
        );
        // sizes are checked before the list is built
        assert!(
            f("0:1:18446744073709551615")
                .unwrap_err()
                .contains("expected 1 to 1000")
        );
        assert!(
            f(&vec!["1"; 1001].join(","))
                .unwrap_err()
                .contains("1001 values")
        );
        assert!(f("").unwrap_err().contains("'' is not a finite number"));
        assert!(f("1,,2").is_err());
        assert!(f("-1").unwrap_err().contains("outside the range"));
        assert!(f("2e3").unwrap_err().contains("[0, 1000] N"));
        assert!(f("NaN").is_err() && f("inf").is_err() && f("1:0:3").is_err());
        assert!(f("1:2").is_err() && f("1:2:3:4").is_err());
    }
}
