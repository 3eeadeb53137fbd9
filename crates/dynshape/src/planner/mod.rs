//! Grasp planning by dynamics shaping (the paper's Sections IV-V): a search over object poses and
//! contact points that keeps the grasps passing every feasibility test and ranks them by the
//! two-step criterion (the smallest singular vector of the output controllability matrix along
//! the precision axis, then the largest condition number `c`, eqs. (12), (13)).
//!
//! - [`planar`]: the paper's planar two-fingered hand, a grid of poses `(x, y, phi)` and contact
//!   pairs along the polygon's faces, with the pair kernel's closed forms;
//! - [`spatial`]: any hand and mesh object in 3-D, `nf` fingers, poses on a grid or sampled
//!   within a budget, contact sets on the mesh, with its own kernel;
//!
//! and what both share: the run-time choice of the instruction set of their hot loops
//! ([`isa`]), the bounded top-K list ([`top_k`]) and the settings of the continuous refinement of
//! the best grasps ([`refine`]), the order of the reported grasps ([`objective`]), and the
//! deterministic parts (shards) of a search ([`part`]). Each planner re-analyses every grasp it
//! reports with [`crate::analysis::analyze`], so a plan's numbers are those `analyze` gives for
//! the grasp.

mod isa;
pub mod objective;
pub mod part;
pub mod planar;
pub mod refine;
pub mod spatial;
pub mod top_k;

pub use isa::Isa;
#[cfg(test)]
pub(crate) use isa::paths_this_cpu_runs as isa_paths_this_cpu_runs;
