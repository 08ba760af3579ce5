//! The paper's reference case: simulate under the swept sine, fit, print the tables.
//! Run: `cargo run --release -p blh --example reference_case [chirp|paper] [dt] [duration]`
use blh::*;

fn print_table(name: &str, c: &[f64], n: usize) {
    println!("{name}");
    for i in 0..n {
        let row: Vec<String> = (0..n).map(|j| format!("{:>10.4}", c[i * n + j])).collect();
        println!("  {}", row.join(" "));
    }
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let phase =
        SweepPhase::from_name(args.get(1).map_or("paper", |s| s.as_str())).expect("chirp or paper");
    let dt: f64 = args.get(2).map_or(0.01, |s| s.parse().unwrap());
    let duration: f64 = args.get(3).map_or(5.0, |s| s.parse().unwrap());
    let load = SweptSine::paper(phase);
    let rec = simulate(
        &BlhParams::default(),
        &load,
        duration,
        dt,
        &IntegratorOptions::default(),
    )?;
    let s = rec.summary;
    println!(
        "x_rms {:.6} v_rms {:.6} r_rms {:.6} peak {:.6} yields {} events {} steps {}",
        s.x_rms, s.v_rms, s.r_rms, s.peak_x, s.n_yield_events, s.n_events, s.n_steps
    );
    println!(
        "energy: in {:.6e} visc {:.6e} hyst {:.6e} residual {:.3e}",
        s.input_work,
        s.viscous_energy,
        s.hysteretic_energy,
        s.energy_residual()
    );
    let fit = fit_surface(&rec.x, &rec.v, &rec.r, &FitOptions::default())?;
    println!(
        "rank {} cond {:.2} nmse {:.5} eps {:.5}",
        fit.rank, fit.condition, fit.nmse, fit.eps
    );
    print_table("C_ij", &fit.surface.coefficients, 4);
    print_table("a'_ij", &fit.surface.normalized_power_series(), 4);
    print_table("a_ij", &fit.surface.power_series()?, 4);
    Ok(())
}
