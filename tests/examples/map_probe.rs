//! Prints what one robot's partial map of a whole scenario costs in memory.
fn main() {
    let path = std::env::args().nth(1).expect("a scenario");
    let scenario = scenarios::load(std::path::Path::new(&path)).unwrap();
    let problem = scenario.to_problem();
    let points = scenario.coordinates.clone().unwrap();
    let sensing = world::sensing::Sensing::new(&scenario);
    let mut map = agent::map::PartialMap::new(scenario.n_types());
    for node in 0..scenario.n_nodes as u32 {
        let delta = sensing.observe(&points, &problem.graph, 0, node).delta(&problem.graph, &points);
        map.merge(&delta);
        if node % 2000 == 0 { eprintln!("{node}"); }
    }
    let (n, s, e) = map.size();
    println!("nodes {n} sensed {s} edges {e} heap {} bytes = {:.1} per edge; arena {:.1} per edge", map.heap_bytes(), map.heap_bytes() as f64 / e as f64, map.arena_len() as f64 / e as f64);
}
