//! What makes an occupancy polygon larger than the runs' hull, at t = 1, 2, 3, 4 s of the
//! shipped maneuvers: the polygon's area at reduction orders 20, 40 and 80 (the sets'
//! boxing), the occupancy of the stored zonotope with its heading interval and with its
//! heading fixed at the centre (the body turned over the heading range), the area of the
//! position set alone, and the linearization error's bound on β' and ψ''.
//!
//! `cargo run --release -p reachtab-precompute --example occupancy_tightness` (from the
//! repository root; about 10 s).

use reachtab_precompute::occupancy_spec::{OccupancyProblem, polygon_area, solve};
use reachtab_precompute::reach::Zonotope;
use reachtab_precompute::reach::occupancy::occupancy_polygon;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!(
        "{:<16} {:>5} {:>4} {:>8} {:>9} {:>9} {:>8} {:>9} {:>9} {:>7}",
        "spec", "order", "t", "polygon", "zonotope", "1 heading", "position", "L beta'", "L psi''", "solve"
    );
    for name in ["evasive_left_10", "evasive_left_15", "evasive_left_20", "brake_15"] {
        let path = format!("specs/occupancy/{name}.toml");
        let base = OccupancyProblem::from_file(std::path::Path::new(&path))?;
        for order in [20, 40, 80] {
            let mut p = base.clone();
            p.settings.order = order;
            let s = match solve(&p, |_| {}) {
                Ok(s) => s,
                Err(e) => {
                    println!("{name:<16} {order:>5}: {e}");
                    continue;
                }
            };
            for k in (0..s.polygons.len()).filter(|k| (k + 1) % 100 == 0) {
                let z = &s.zonotopes[k];
                let zonotope = polygon_area(&occupancy_polygon(z, &p.vehicle, 32)?);
                let mut g = z.generators().clone();
                g.row_mut(1).fill(0.0);
                let fixed = Zonotope::new(z.center().clone(), g)?;
                let one_heading = polygon_area(&occupancy_polygon(&fixed, &p.vehicle, 32)?);
                let position: Vec<[f32; 2]> =
                    z.project(&[4, 5])?.polygon()?.iter().map(|v| [v[0] as f32, v[1] as f32]).collect();
                let l = &s.remainders[k];
                println!(
                    "{name:<16} {order:>5} {:>4.1} {:>8.2} {:>9.2} {:>9.2} {:>8.2} {:>9.3} {:>9.3} {:>6.2}s",
                    (k + 1) as f64 * p.step,
                    polygon_area(&s.polygons[k]),
                    zonotope,
                    one_heading,
                    polygon_area(&position),
                    l[0].rad(),
                    l[2].rad(),
                    s.wall_time_s
                );
            }
        }
    }
    Ok(())
}
