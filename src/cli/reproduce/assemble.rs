//! The assembly of `aero reproduce`: the paper's three tables (Markdown and CSV), the
//! learning-curve figure of each car, `summary.md` and `results.json`, all read from the
//! cells' folders, so the tables come out the same wherever and in whatever order the cells
//! ran.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use super::super::CliError;
use super::cells::{self, Cell, Kind, Settings, FULL};
use aero::design::{plot_curves, CurvePoint, Ratios, Report, Series, CURVES_HEADER};
use aero::model::PRESETS;
use aero::tunnel::Metrics;
use aero::Error;

/// One row of the paper's tables.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// Car preset.
    pub car: String,
    /// Objective name.
    pub objective: String,
    /// `ppo`, `cmaes`, `random` or `ppo-transfer` (F1 policy, no retraining).
    pub method: String,
    /// The held-out report.
    pub report: Report,
}

fn pm(v: f64, se: f64) -> String {
    if se.is_finite() {
        format!("{v:.4} ± {se:.4}")
    } else {
        format!("{v:.4}")
    }
}

/// Writes one of the paper's tables (`name`: drag, ke or vcc) as Markdown and CSV.
fn write_table(out: &Path, name: &str, title: &str, rows: &[Row]) -> aero::Result<String> {
    let get = |r: &Report| -> (f64, f64, f64, f64, f64, f64) {
        match name {
            "drag" => (
                r.original.drag_force,
                r.original_stderr.drag_force,
                r.optimised.drag_force,
                r.optimised_stderr.drag_force,
                r.improvement_pct.drag_force,
                r.improvement_stderr_pct.drag_force,
            ),
            "ke" => (
                r.original.kinetic_energy,
                r.original_stderr.kinetic_energy,
                r.optimised.kinetic_energy,
                r.optimised_stderr.kinetic_energy,
                r.improvement_pct.kinetic_energy,
                r.improvement_stderr_pct.kinetic_energy,
            ),
            _ => (
                r.original.collision_count,
                r.original_stderr.collision_count,
                r.optimised.collision_count,
                r.optimised_stderr.collision_count,
                r.improvement_pct.collision_count,
                r.improvement_stderr_pct.collision_count,
            ),
        }
    };
    // The lattice cross-check of each design, when it was run.
    let lattice = |r: &Report| -> f64 {
        r.improvement_pct_lattice.map_or(f64::NAN, |i| match name {
            "drag" => i.drag_force,
            "ke" => i.kinetic_energy,
            _ => i.collision_count,
        })
    };
    let mut md = format!(
        "## {title}\n\n| car | objective | method | original | optimised | improvement % | ΔH_s % | lattice % |\n|---|---|---|---|---|---|---|---|\n"
    );
    let mut csv = String::from(
        "car,objective,method,original,original_stderr,optimised,optimised_stderr,improvement_pct,improvement_stderr_pct,heightmap_sum_pct,lattice_pct\n",
    );
    for row in rows {
        let (o, ose, d, dse, p, pse) = get(&row.report);
        let hs = row.report.improvement_pct.heightmap_sum;
        let lat = lattice(&row.report);
        let lat_md = if lat.is_finite() {
            format!("{lat:+.2}")
        } else {
            "–".to_string()
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {:+.2} ± {:.2} | {:+.2} | {lat_md} |",
            row.car,
            row.objective,
            row.method,
            pm(o, ose),
            pm(d, dse),
            p,
            pse,
            hs
        );
        let _ = writeln!(
            csv,
            "{},{},{},{o},{ose},{d},{dse},{p},{pse},{hs},{lat}",
            row.car, row.objective, row.method
        );
    }
    aero::safe_file::write(&out.join(format!("table_{name}.md")), md.as_bytes())?;
    aero::safe_file::write(&out.join(format!("table_{name}.csv")), csv.as_bytes())?;
    Ok(md)
}

/// The learning curve of a cell, from its `curves.csv` (the figures use the ratios; the
/// metrics read back are those the file holds).
fn read_curve(out: &Path, cell: &Cell) -> Result<Vec<CurvePoint>, CliError> {
    let path = out.join(cell.dir()).join("curves.csv");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| Error::io(&path, format!("cannot read the cell's curve: {e}")))?;
    let mut lines = text.lines();
    if lines.next() != Some(CURVES_HEADER) {
        return Err(Error::format(&path, "the header is not that of curves.csv").into());
    }
    let mut curve = Vec::new();
    for (k, line) in lines.enumerate() {
        let bad = |what: &str| Error::format(&path, format!("line {}: {what}", k + 2));
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != 12 {
            return Err(bad("expected 12 fields").into());
        }
        let step: u64 = fields[1].parse().map_err(|_| bad("step is not a count"))?;
        let mut v = [0.0f64; 10];
        for (slot, text) in v.iter_mut().zip(&fields[2..]) {
            *slot = text.parse().map_err(|_| bad("not a number"))?;
        }
        curve.push(CurvePoint {
            step,
            improvement: v[0],
            best_improvement: v[1],
            ratios: Ratios {
                drag: v[2],
                kinetic_energy: v[3],
                collision_count: v[4],
                heightmap_sum: v[5],
            },
            metrics: Metrics {
                drag_force: v[6],
                kinetic_energy: v[7],
                collision_count: v[8],
                heightmap_sum: v[9],
                ..Metrics::default()
            },
        });
    }
    Ok(curve)
}

/// Writes the tables, figures, `summary.md` and `results.json` into `out` from the cells'
/// folders, which must all have run with `settings`. `wall_seconds` is the experiment's
/// wall time for the summary (`None`: the cells' times summed). Returns the rows.
pub fn assemble(
    out: &Path,
    settings: &Settings,
    wall_seconds: Option<f64>,
) -> Result<(Vec<Row>, String), CliError> {
    let all = cells::matrix();
    let mut rows = Vec::with_capacity(all.len());
    for cell in &all {
        let report = cells::read_report(out, cell, settings)?;
        rows.push(Row {
            car: cell.car.to_string(),
            objective: cell.objective.to_string(),
            method: cell.kind.name().to_string(),
            report,
        });
    }
    for car in PRESETS {
        let mut curves = Vec::new();
        for cell in all.iter().filter(|c| c.car == *car && c.objective == FULL) {
            if let Kind::Run(method) = cell.kind {
                curves.push((method.name(), read_curve(out, cell)?));
            }
        }
        let series: Vec<Series> = curves
            .iter()
            .map(|(label, points)| Series { label, points })
            .collect();
        plot_curves(
            &out.join(format!("curves_{car}.png")),
            &format!("{car} / {FULL}: PPO, CMA-ES and random search"),
            &series,
        )?;
    }
    let mut summary = format!(
        "# aero reproduce{}\n\nCars {}, {} columns along each; PPO {} environment steps per run \
         (CMA-ES and random search: the same number of tunnel evaluations); seed {}; every \
         number re-measured on {} held-out seeds (± one standard error). `ppo-transfer` is the \
         F1 ke+df+vcc policy applied to the other cars without retraining. The lattice column \
         is the same design's change in the lattice tunnel (training grid, from rest).\n\n",
        if settings.quick { " --quick" } else { "" },
        PRESETS.join(", "),
        settings.nx,
        settings.steps,
        settings.seed,
        settings.config.heldout.seeds
    );
    for (name, title) in [
        ("drag", "Drag force (N)"),
        ("ke", "Kinetic energy of the air (J)"),
        ("vcc", "Voxel collision count"),
    ] {
        summary.push_str(&write_table(out, name, title, &rows)?);
        summary.push('\n');
    }
    match wall_seconds {
        Some(s) => {
            let _ = writeln!(summary, "Total wall time: {s:.0} s.");
        }
        None => {
            let cells: f64 = rows.iter().map(|r| r.report.seconds).sum();
            let _ = writeln!(
                summary,
                "Run time of the cells, summed: {cells:.0} s (they may have run side by side)."
            );
        }
    }
    aero::safe_file::write(&out.join("summary.md"), summary.as_bytes())?;
    let json = serde_json::to_string_pretty(&rows).map_err(|e| Error::invalid(e.to_string()))?;
    aero::safe_file::write(&out.join("results.json"), json.as_bytes())?;
    Ok((rows, summary))
}
