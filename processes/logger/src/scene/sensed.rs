//! What a look-ahead sensor saw, in the car's 3D view.

use emsus_types::samples::LookAhead;

use super::{CarView, f32x3};

impl CarView {
    /// Where the sensed points of a frame are drawn in the scene of car `index`, its front wheels
    /// `moved_m` on since the frame was taken: per track, (x from the centre of gravity, y, z).
    pub fn sensed_points(&self, index: usize, sample: &LookAhead, moved_m: f64) -> Vec<[f32; 3]> {
        let y0 = index as f64 * self.car_spacing_m();
        let e = self.exaggeration;
        (0..2)
            .flat_map(|side| {
                sample.track_m(side).iter().enumerate().map(move |(i, h)| {
                    let x =
                        self.cg_to_front_m + sample.near_m + i as f64 * sample.spacing_m - moved_m;
                    f32x3([x, y0 + self.y_m(side), e * h])
                })
            })
            .collect()
    }
}
