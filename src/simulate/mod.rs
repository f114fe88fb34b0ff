//! `reachtab simulate`: closed-loop studies on tables.

mod acc;
mod fastrack;
pub(crate) mod intersection;
pub(crate) mod occupancy;
mod pursuit_evasion;

use crate::Outcome;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    study: Study,
}

#[derive(clap::Subcommand)]
enum Study {
    /// Kogiso et al.'s toy cars: MPC tracking of an oval with the reachability supervisor
    /// against a pursuer (needs a table from specs/pursuit_evasion.toml). Exit code 1 if any
    /// trial collides.
    PursuitEvasion(pursuit_evasion::Args),
    /// FaSTrack planning with the bound: a Dubins car tracks an A* planner through random box
    /// worlds, obstacles inflated by the table's bound (a table from
    /// specs/fastrack_dubins*.toml); or the 10D near-hover quadrotor through random 3D rooms,
    /// obstacles inflated by the box of its chain bounds (`--table` from
    /// specs/fastrack_quad10d_x.toml, `--table-z` from specs/fastrack_quad10d_z.toml); or the
    /// 5D car behind a Dubins planner (a table from specs/fastrack_car5d.toml) through random
    /// 8 x 5 m worlds (8 boxes of 0.27-1 m), the planner running hybrid A* over Dubins arcs; with `--open-space`, in
    /// open space against worst-case or random planner turns. Exit code 1 if any run collides
    /// or leaves a table (the open-space car: or overshoots its start's value by more than
    /// 1.5 position cells, or leaves its speed or turn-rate limits by more than V/10).
    Fastrack(fastrack::Args),
    /// Verma & Del Vecchio's intersection: vehicle 1 at a nominal 500 mm/s under the
    /// least-restrictive override, vehicle 2's driver in a hidden mode (accelerate or brake)
    /// that the mode estimator narrows from its positions. Collisions are overlaps in the
    /// conflict area at any instant (not only at samples). By default the exact override on
    /// the swept (continuous-time) sets, delay-aware for `--delay-steps`; `--predict K` runs
    /// the paper's K-step prediction instead, and `--sets sampled` the paper's sets. Exit code
    /// 1 if any trial collides.
    Intersection(intersection::Args),
    /// Magdici & Althoff's safe adaptive cruise control: a host behind each real NGSIM US-101
    /// leader (the shipped 20-vehicle subset, or `--data FILE...`), the MPC on jerk under the
    /// emergency switch with the table's d_safe, or PI / IDM baselines without a switch.
    /// Collisions are checked at 1 ms within every 0.1 s step. Exit code 1 if any run
    /// collides.
    Acc(acc::Args),
    /// Althoff & Dolan's controlled vehicle: Monte-Carlo runs of an occupancy table's
    /// nonlinear closed loop (random initial states in the set, the set's vertices among them,
    /// random noise signals within their bounds), every body corner checked against the
    /// occupancy at every substep; the occupancy's area over the runs' hull per second; the
    /// scene's verdict (road, oncoming car) from the run-time check. Exit code 1 if any run
    /// leaves the occupancy.
    Occupancy(occupancy::Args),
}
pub fn run(args: Args) -> anyhow::Result<Outcome> {
    match args.study {
        Study::PursuitEvasion(a) => pursuit_evasion::run(a),
        Study::Fastrack(a) => fastrack::run(a),
        Study::Intersection(a) => intersection::run(a),
        Study::Acc(a) => acc::run_cli(a),
        Study::Occupancy(a) => occupancy::run(a),
    }
}
