//! Samples exchanged between the parts of a run. They are plain data in corner order; the bus
//! issue gives them their fixed `#[repr(C)]` layout on shared memory.

/// The road heights under the four wheels (FL, FR, RL, RR) for one step [t_k, t_k+1) (m):
/// the step protocol's `RoadSample{k}`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RoadWindow {
    /// At t_k.
    pub start_m: [f64; 4],
    /// At t_k + dt / 2.
    pub mid_m: [f64; 4],
    /// At t_k + dt.
    pub end_m: [f64; 4],
}
