//! The refinement, work-precision and stability studies' runs, and writing a table.

use super::*;

/// Prints `table` and writes it to `markdown` if asked.
pub(super) fn finish(table: &str, markdown: Option<PathBuf>) -> Result<()> {
    emit(&format!("{table}\n"))?;
    if let Some(path) = markdown {
        std::fs::write(&path, table).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

pub(super) fn run_refinement(a: RefinementArgs) -> Result<()> {
    anyhow::ensure!(!a.factors.is_empty(), "--factors needs at least one refinement factor");
    anyhow::ensure!(
        a.factors.windows(2).all(|w| w[1] > w[0]) && a.factors[0] > 0.0,
        "--factors must be positive and ascending (got {:?})",
        a.factors
    );
    let scenes = if a.scenes.is_empty() {
        vec![
            PathBuf::from("twin-config/bench/b1-f2.toml"),
            PathBuf::from("twin-config/burger-f2.toml"),
        ]
    } else {
        a.scenes
    };
    let mut tables = String::new();
    for path in &scenes {
        let scene = Scene::load(path)?;
        let config = refinement::StudyConfig {
            refine: a.refine,
            factors: a.factors.clone(),
            repeats: a.repeats.max(1),
            max_timed_s: a.max_timed_s,
            integrators: a.integrators.clone(),
        };
        for table in refinement::run(&scene, &config, |line| eprintln!("{line}"))? {
            emit(&format!("{table}\n"))?;
            tables.push_str(&table);
            tables.push('\n');
        }
    }
    match a.markdown {
        Some(path) => std::fs::write(&path, tables).with_context(|| format!("writing {}", path.display())),
        None => Ok(()),
    }
}

pub(super) fn run_work_precision(a: WorkPrecisionArgs) -> Result<()> {
    for (name, v) in [
        ("--reference-mesh", a.reference_mesh),
        ("--reference-time", a.reference_time),
    ] {
        anyhow::ensure!(v.is_finite() && v > 0.0, "{name} must be a positive factor (got {v})");
    }
    for v in a.mesh.iter().chain(&a.time) {
        anyhow::ensure!(
            v.is_finite() && *v > 0.0,
            "--mesh and --time take positive factors (got {v})"
        );
    }
    anyhow::ensure!(!a.scenes.is_empty(), "--scenes: no scene to sweep");
    let config = wp::SweepConfig {
        tiers: a.tiers,
        measured_pan: if a.measured_pan { vec![false, true] } else { vec![false] },
        mesh_factors: a.mesh,
        time_factors: a.time,
        integrators: a.integrators,
        reference_mesh_factor: a.reference_mesh,
        reference_time_factor: a.reference_time,
        repeats: a.repeats.max(1),
        max_timed_s: a.max_timed_s,
    };
    eprintln!(
        "work-precision: {} scene(s) × {} runs (× {} repeats), each against its reference",
        a.scenes.len(),
        config.runs(),
        config.repeats
    );
    // Each scene's points go to `<csv>.partial` as they are measured, so that a long sweep that
    // stops keeps them; the table itself (compiled into the binary) is replaced only when the
    // whole sweep has run.
    let partial = a.csv.with_extension("csv.partial");
    let mut points = Vec::new();
    for path in &a.scenes {
        let scene = Scene::load(path)?;
        let swept = wp::sweep(&scene, &config, |line| eprintln!("  {line}")).with_context(|| {
            format!(
                "sweeping {path} (the scenes before it are in {}; {} is unchanged)",
                partial.display(),
                a.csv.display()
            )
        })?;
        points.extend(swept);
        write_file(&partial, |out| wp::write_csv(&points, out))?;
    }
    std::fs::rename(&partial, &a.csv)
        .with_context(|| format!("moving {} to {}", partial.display(), a.csv.display()))?;
    wp::write_svg(&points, &a.svg).map_err(|e| anyhow::anyhow!("writing {}: {e}", a.svg.display()))?;
    emit(&wp::front_table(&points))?;
    if points.iter().any(|p| p.scene == "burger-f2") {
        emit(&format!("Speed targets:\n{}", wp::targets_table(&points)))?;
    }
    eprintln!("wrote {} and {}", a.csv.display(), a.svg.display());
    Ok(())
}

pub(super) fn run_stability(a: StabilityArgs) -> Result<()> {
    anyhow::ensure!(
        a.reference_refinement.is_finite() && a.reference_refinement >= 1.0,
        "--reference-refinement must be at least 1 (got {})",
        a.reference_refinement
    );
    for &v in &a.steps {
        anyhow::ensure!(v.is_finite() && v > 0.0, "--steps takes positive seconds (got {v})");
    }
    let scene = Scene::load(&a.scene)?;
    anyhow::ensure!(
        scene.hob.is_some() || a.setpoints.len() <= 1,
        "scene '{}' has no hob: its pan temperature is prescribed, there is no setpoint to vary",
        scene.name
    );
    let grid = stability::StabilityGrid {
        integrators: a.integrators,
        max_steps_s: a.steps,
        setpoints_c: a.setpoints,
        reference_refinement: a.reference_refinement,
    };
    eprintln!(
        "stability map of {}: {} integrators × {} steps × {} setpoints",
        scene.name,
        grid.integrators.len(),
        grid.max_steps_s.len(),
        grid.setpoints_c.len()
    );
    let points = stability::map(&scene, &grid, |line| eprintln!("{line}"))?;
    let table = stability::markdown(&points, &grid);
    let clean = points.iter().filter(|p| p.clean()).count();
    emit(&format!(
        "{table}\n{clean} of {} runs ran to the end with no failed step and no shape held\n",
        points.len()
    ))?;
    match a.markdown {
        Some(path) => std::fs::write(&path, &table).with_context(|| format!("writing {}", path.display())),
        None => Ok(()),
    }
}
