//! `threadcam design`: the seed 001 3D optical path model for given structural
//! parameters (FoV trapezoid, prism size, accessibility constraints, teeth in view),
//! its sensitivity table (seed Table 1 style) and, with `--optimise`, the
//! Levenberg-Marquardt search for parameters that meet the requirement (seed 5.1).

use super::print_json;
use crate::{BadInput, Infeasible};
use serde::Serialize;
use threadcam_internal::design::{
    self, Evaluation, OptimiseOptions, OptimiseReport, Param, Requirement, SensitivityTable, Steps,
    Structure,
};

/// Arguments of `threadcam design`.
#[derive(clap::Args)]
pub struct Args {
    /// Starting parameter set: seed-3.3 (the seed's sec. 3.3 constants), fig4a, fig4b,
    /// fig4c (its Fig. 4 configurations). The flags below override single values.
    #[arg(long, default_value = "seed-3.3", value_name = "NAME")]
    preset: String,
    /// Camera optical centre below the plane X = 0, mm.
    #[arg(long, allow_hyphen_values = true, value_name = "MM")]
    h: Option<f64>,
    /// Camera optical centre from the plane Z = 0 (the prism's top edge), mm.
    #[arg(long, allow_hyphen_values = true, value_name = "MM")]
    l: Option<f64>,
    /// Angle between camera axis and laser axis, degrees.
    #[arg(long, allow_hyphen_values = true, value_name = "DEG")]
    phi: Option<f64>,
    /// Laser centre to the prism's top edge, mm.
    #[arg(long, allow_hyphen_values = true, value_name = "MM")]
    d1: Option<f64>,
    /// Laser fan angle, degrees.
    #[arg(long, allow_hyphen_values = true, value_name = "DEG")]
    gamma: Option<f64>,
    /// Focal length, mm.
    #[arg(long, allow_hyphen_values = true, value_name = "MM")]
    f: Option<f64>,
    /// Sensor size along Y (horizontal; each mirror uses half), mm.
    #[arg(long, allow_hyphen_values = true, value_name = "MM")]
    sx: Option<f64>,
    /// Sensor size in the XZ plane (vertical), mm.
    #[arg(long, allow_hyphen_values = true, value_name = "MM")]
    sy: Option<f64>,
    /// Coupling (thread) radius: the object plane is Y = -r, mm.
    #[arg(long, allow_hyphen_values = true, value_name = "MM")]
    r: Option<f64>,
    /// Feed depth of the prism below the coupling's end face, mm.
    #[arg(long, allow_hyphen_values = true, value_name = "MM")]
    dz: Option<f64>,
    /// Thread pitch, mm (default: API 5B round thread, 8 TPI = 3.175 mm).
    #[arg(
        long,
        allow_hyphen_values = true,
        value_name = "MM",
        conflicts_with = "tpi"
    )]
    pitch: Option<f64>,
    /// Threads per inch (instead of --pitch).
    #[arg(long, allow_hyphen_values = true, value_name = "N")]
    tpi: Option<f64>,
    /// Minimum whole teeth the laser strip must show.
    #[arg(
        long,
        default_value_t = 11.0,
        allow_hyphen_values = true,
        value_name = "N"
    )]
    min_teeth: f64,
    /// Finite-difference step for lengths (sensitivity and the LM Jacobian), mm;
    /// within 1e-6..=1 (smaller steps vanish in the rounding of mm-sized lengths).
    #[arg(
        long,
        default_value_t = 0.01,
        allow_hyphen_values = true,
        value_name = "MM"
    )]
    step_mm: f64,
    /// Finite-difference step for angles, degrees; within 1e-6..=1.
    #[arg(
        long,
        default_value_t = 0.01,
        allow_hyphen_values = true,
        value_name = "DEG"
    )]
    step_deg: f64,
    /// Skip the sensitivity table.
    #[arg(long)]
    no_sensitivity: bool,
    /// Also print every point of the construction (F_i, J_i, ...).
    #[arg(long)]
    points: bool,
    /// Exit 4 when the design violates a constraint or the tooth count.
    #[arg(long)]
    check: bool,
    /// Search parameters that meet the requirement (Levenberg-Marquardt, seed 5.1);
    /// exits 4 when the result still violates it.
    #[arg(long, visible_alias = "optimize")]
    optimise: bool,
    /// Parameters the optimiser may move, comma-separated.
    #[arg(long, default_value = "h,l,phi,d1,gamma", value_name = "LIST")]
    free: String,
    /// Constraint margin the optimiser keeps, mm.
    #[arg(
        long,
        default_value_t = 0.5,
        allow_hyphen_values = true,
        value_name = "MM"
    )]
    margin: f64,
    /// Weight of the optimiser's pull towards the start (per 10 mm or 1 deg).
    #[arg(
        long,
        default_value_t = 0.01,
        allow_hyphen_values = true,
        value_name = "W"
    )]
    pull: f64,
    /// Weight of the optimiser's pull towards a small prism (H1, H2, L3, L4); 0 is off.
    /// There are no parameter bounds besides the model's domain: with d1 and gamma free
    /// it drives d1 to 0 and gamma towards 90 deg (feasible in the seed's model, not a
    /// fixture); restrict --free when using it.
    #[arg(
        long,
        default_value_t = 0.0,
        allow_hyphen_values = true,
        value_name = "W"
    )]
    compact: f64,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Output {
    evaluation: Evaluation,
    feasible: bool,
    failing: Vec<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    sensitivity: Option<SensitivityTable>,
    #[serde(skip_serializing_if = "Option::is_none")]
    optimisation: Option<OptimiseReport>,
}

fn bad(e: impl std::fmt::Display) -> anyhow::Error {
    BadInput(e.to_string()).into()
}

fn structure(args: &Args) -> anyhow::Result<Structure> {
    let mut s = Structure::preset(&args.preset).map_err(bad)?;
    let overrides = [
        (Param::H, args.h),
        (Param::L, args.l),
        (Param::Phi, args.phi),
        (Param::D1, args.d1),
        (Param::Gamma, args.gamma),
        (Param::F, args.f),
        (Param::Sx, args.sx),
        (Param::Sy, args.sy),
        (Param::R, args.r),
        (Param::Dz, args.dz),
    ];
    for (p, v) in overrides {
        if let Some(v) = v {
            s.set(p, v);
        }
    }
    s.validate().map_err(bad)?;
    Ok(s)
}

fn requirement(args: &Args) -> anyhow::Result<Requirement> {
    let pitch = match (args.pitch, args.tpi) {
        (Some(p), _) => p,
        (None, Some(t)) if t.is_finite() && t > 0.0 => 25.4 / t,
        (None, Some(t)) => return Err(bad(format!("--tpi {t}: must be > 0"))),
        (None, None) => Requirement::default().pitch,
    };
    Ok(Requirement {
        pitch,
        min_teeth: args.min_teeth,
    })
}

fn failing(e: &Evaluation) -> Vec<&'static str> {
    let mut f: Vec<&'static str> = e
        .constraints
        .list()
        .iter()
        .filter(|(_, c)| !c.ok)
        .map(|(n, _)| *n)
        .collect();
    if !e.strip.teeth_ok {
        f.push("teeth");
    }
    f
}

fn structure_text(s: &Structure) -> String {
    Param::ALL
        .iter()
        .map(|&p| {
            let v = format!("{:.4}", s.get(p));
            let v = v.trim_end_matches('0').trim_end_matches('.');
            format!("{} {} {}", p.key(), v, p.unit())
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn evaluation_text(e: &Evaluation, points: bool) {
    let im = &e.imaging;
    out!("structure: {}", structure_text(&e.structure));
    out!(
        "FoV trapezoid on Y = -r:  H_a {:.3} mm  L1 {:.3} mm  L2 {:.3} mm",
        im.h_a,
        im.l1,
        im.l2
    );
    out!(
        "prism effective region:   H1 {:.3} mm  H2 {:.3} mm  L3 {:.3} mm  L4 {:.3} mm",
        im.h1,
        im.h2,
        im.l3,
        im.l4
    );
    out!(
        "object distance along the mirrored axis: {:.3} mm",
        im.object_distance
    );
    for (i, b) in e.corner_beyond_wall.iter().enumerate() {
        if *b {
            out!(
                "warning: sensor-corner ray l{} meets the mirror beyond the wall (|F{}y| > r): J{} is not seen through the mirror",
                i + 1,
                i + 1,
                i + 1
            );
        }
    }
    out!("accessibility constraints (seed sec. 3.2):");
    let c = &e.constraints;
    let ok = |b: bool| if b { "ok" } else { "FAIL" };
    out!(
        "  d_l  = J6z - J1z        {:>9.3} mm   > 0        {}",
        c.d_l.value,
        ok(c.d_l.ok)
    );
    out!(
        "  U_r  = J4x - J6x        {:>9.3} mm   < 0        {}",
        c.u_r.value,
        ok(c.u_r.ok)
    );
    out!(
        "  D_w  = J6x - J3x        {:>9.3} mm   < 0        {}",
        c.d_w.value,
        ok(c.d_w.ok)
    );
    out!(
        "  |F_c2| (prism enters)   {:>9.3} mm  <= r {:<6} {}",
        c.f_c2.value,
        c.f_c2.bound,
        ok(c.f_c2.ok)
    );
    out!(
        "  F_m = |F_I2| (end face) {:>9.3} mm  <= r {:<6} {}",
        c.f_i2.value,
        c.f_i2.bound,
        ok(c.f_i2.ok)
    );
    let st = &e.strip;
    out!(
        "laser strip: |J5J6| {:.3} mm, in view {:.3} mm = {:.2} pitches of {:.4} mm -> {} whole teeth (>= {}) {}",
        st.length,
        st.visible,
        st.teeth,
        e.requirement.pitch,
        st.whole_teeth,
        e.requirement.min_teeth,
        ok(st.teeth_ok)
    );
    if points {
        let p = &e.points;
        let f = |v: [f64; 3]| format!("({:.4}, {:.4}, {:.4})", v[0], v[1], v[2]);
        out!("points (mm):");
        out!("  O_c {}  O_cr {}", f(p.o_c), f(p.o_cr));
        for i in 0..4 {
            out!(
                "  l{} {}  F{} {}  J{} {}",
                i + 1,
                f(p.l[i]),
                i + 1,
                f(p.f[i]),
                i + 1,
                f(p.j[i])
            );
        }
        out!("  O_e {}  O_er {}", f(p.o_e), f(p.o_er));
        out!("  F5 {}  F6 {}", f(p.f5), f(p.f6));
        out!("  J5 {}  J6 {}", f(p.j5), f(p.j6));
        out!("  J5r {}  J6r {}", f(p.j5r), f(p.j6r));
        out!("  F_c1 {}  F_c2 {}  F_I2 {}", f(p.fc1), f(p.fc2), f(p.fi2));
    }
}

fn sensitivity_text(t: &SensitivityTable) {
    out!(
        "sensitivity (seed Table 1 style): {}, step {} mm / {} deg; d(row)/d(column) per column unit",
        t.method,
        t.steps.mm,
        t.steps.deg
    );
    let mut head = format!("  {:<6}", "");
    for (p, u) in t.params.iter().zip(&t.param_units) {
        head.push_str(&format!("{:>10}", format!("{}/{}", p.key(), u)));
    }
    out!("{head}");
    for r in &t.rows {
        let mut line = format!("  {:<6}", r.output.key());
        for v in &r.per_unit {
            match v {
                Some(v) if v.abs() < 1e-9 => line.push_str(&format!("{:>10}", "0")),
                Some(v) => line.push_str(&format!("{v:>10.4}")),
                None => line.push_str(&format!("{:>10}", "-")),
            }
        }
        out!("{line}");
    }
}

/// Runs `threadcam design`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let s = structure(args)?;
    let req = requirement(args)?;
    let steps = Steps {
        mm: args.step_mm,
        deg: args.step_deg,
    };
    // A step below 1e-6 of a mm-sized length is lost in rounding (a table of zeros);
    // one above 1 is no longer a derivative.
    let range = 1e-6..=1.0;
    if !(range.contains(&steps.mm) && range.contains(&steps.deg)) {
        return Err(bad(format!(
            "--step-mm {} / --step-deg {}: each must be within 1e-6..=1",
            steps.mm, steps.deg
        )));
    }
    let optimisation = if args.optimise {
        let free = args
            .free
            .split(',')
            .filter(|x| !x.trim().is_empty())
            .map(Param::parse)
            .collect::<Result<Vec<_>, _>>()
            .map_err(bad)?;
        let opts = OptimiseOptions {
            free,
            margin: args.margin,
            pull: args.pull,
            compact: args.compact,
            steps,
            ..OptimiseOptions::default()
        };
        Some(design::optimise(&s, &req, &opts).map_err(bad)?)
    } else {
        None
    };
    // The reported design: the optimiser's result, else the given structure.
    let evaluation = match &optimisation {
        Some(o) => o.result.clone(),
        None => design::evaluate(&s, &req).map_err(bad)?,
    };
    let sensitivity = if args.no_sensitivity {
        None
    } else {
        Some(design::sensitivity_table(&evaluation.structure, &req, &steps).map_err(bad)?)
    };
    let fails = failing(&evaluation);
    let feasible = fails.is_empty();
    if args.json {
        print_json(&Output {
            evaluation,
            feasible,
            failing: fails.clone(),
            sensitivity,
            optimisation: optimisation.clone(),
        })?;
    } else {
        if let Some(o) = &optimisation {
            out!(
                "optimisation (Levenberg-Marquardt, free: {}): {} iterations, {:?}; start {}",
                o.options
                    .free
                    .iter()
                    .map(|p| p.key())
                    .collect::<Vec<_>>()
                    .join(","),
                o.iterations,
                o.stop,
                if o.start.feasible() {
                    "feasible".to_string()
                } else {
                    format!("failing {}", failing(&o.start).join(", "))
                }
            );
            out!("start:  {}", structure_text(&o.start.structure));
            out!("result:");
        }
        evaluation_text(&evaluation, args.points);
        if let Some(t) = &sensitivity {
            sensitivity_text(t);
        }
        if feasible {
            out!("design: feasible");
        } else {
            out!("design: fails {}", fails.join(", "));
        }
    }
    if !feasible && (args.check || args.optimise) {
        return Err(Infeasible(format!("design fails {}", fails.join(", "))).into());
    }
    Ok(())
}
