//! Plane geometry for the graph generator: exact predicates on lattice points
//! ([`predicates`]), the Delaunay triangulation ([`delaunay`]), the clipped Voronoi diagram
//! ([`voronoi`]) and a bucket grid for radius and nearest-neighbour queries ([`spatial`]).
//!
//! **Invariant:** no floating-point rounding decides a combinatorial question: orientation and
//! in-circle tests are exact on the generator's integer lattice.

pub mod delaunay;
pub mod predicates;
pub mod spatial;
pub mod voronoi;
