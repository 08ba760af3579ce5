//! Convergence of the event-locating RK4 on the reference case (paper sweep, dt = 0.01 s):
//! max |x - x_ref| / max |x_ref| against a 256-substep reference, and the energy residual.
//! Run: `cargo run --release -p blh --example convergence`
use blh::*;

fn run(substeps: usize) -> Record {
    let o = IntegratorOptions {
        substeps,
        ..Default::default()
    };
    simulate(
        &BlhParams::default(),
        &SweptSine::paper(SweepPhase::Paper),
        5.0,
        0.01,
        &o,
    )
    .unwrap()
}

fn main() {
    let exact = run(256);
    let peak = exact.x.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    println!(
        "| substeps | internal step [s] | max rel. error of x | observed order | energy residual / input work |"
    );
    println!("|---|---|---|---|---|");
    let mut prev: Option<f64> = None;
    for s in [1, 2, 4, 8, 16, 32] {
        let r = run(s);
        let e =
            r.x.iter()
                .zip(&exact.x)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
                / peak;
        let order = prev.map_or("".to_string(), |p| format!("{:.2}", (p / e).log2()));
        let res = r.summary.energy_residual().abs() / r.summary.input_work;
        println!(
            "| {s} | {:.2e} | {e:.2e} | {order} | {res:.1e} |",
            0.01 / s as f64
        );
        prev = Some(e);
    }
}
