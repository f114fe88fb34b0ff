//! Shared by the end-to-end tests, the precompute tests and the solver bench (each includes
//! this file with `#[path]`): specs derived from the shipped ones, so they cannot drift apart.

/// The shipped `specs/air3d.toml` with another grid size and horizon and extra `[solve]` keys
/// (the `[solve]` table is the file's last, so appended lines land in it).
pub fn air3d_spec(n: [usize; 3], horizon: f64, extra: &str) -> String {
    let shipped = include_str!("../../specs/air3d.toml");
    let (grid, time) = ("n = [51, 40, 50]", "horizon = 2.8");
    assert!(shipped.contains(grid) && shipped.contains(time), "specs/air3d.toml changed its grid or horizon line");
    let s = shipped
        .replace(grid, &format!("n = [{}, {}, {}]", n[0], n[1], n[2]))
        .replace(time, &format!("horizon = {horizon}"));
    format!("{s}\n{extra}\n")
}
