//! The car in 3D as Rerun sees it: the static parts logged once, and each pose's shapes sent.

#[allow(unused_imports)]
use super::*;

fn colour(c: [u8; 3]) -> rerun::components::Color {
    rerun::components::Color::from_rgb(c[0], c[1], c[2])
}

/// Logs what does not change of the car under `path` (`car` or `passive/car`): sizes, colours
/// that do not change, labels.
pub fn log_static(
    rec: &rerun::RecordingStream,
    path: &str,
    label: &str,
    passive: bool,
    view: &CarView,
) -> rerun::RecordingStreamResult<()> {
    let body = if passive { BODY_PASSIVE } else { BODY };
    let half_length = (view.cg_to_front_m + view.cg_to_rear_m) / 2.0 + OVERHANG_M;
    let half_width = view.half_track_m[0].max(view.half_track_m[1]);
    rec.log_static(
        format!("{path}/body"),
        &rerun::Boxes3D::update_fields()
            .with_half_sizes([f32x3([half_length, half_width, BODY_HALF_HEIGHT_M])])
            .with_colors([colour(body)])
            .with_labels([label])
            // Edges only: the struts and arrows inside stay visible.
            .with_radii([0.012f32]),
    )?;
    // The cylinders' axis (z) turned to the axle (y).
    let axle = axis_quat([1.0, 0.0, 0.0], std::f64::consts::FRAC_PI_2).map(|c| c as f32);
    rec.log_static(
        format!("{path}/wheels"),
        &rerun::Cylinders3D::update_fields()
            .with_lengths([WHEEL_WIDTH_M as f32; 4])
            .with_radii([WHEEL_RADIUS_M as f32; 4])
            .with_quaternions([rerun::Quaternion::from_xyzw(axle); 4])
            .with_fill_mode(rerun::FillMode::Solid),
    )?;
    rec.log_static(
        format!("{path}/force"),
        &rerun::Arrows3D::update_fields().with_radii([0.03f32]),
    )?;
    rec.log_static(
        format!("{path}/road"),
        &rerun::LineStrips3D::update_fields()
            .with_colors([colour(ROAD)])
            .with_radii([0.015f32]),
    )
}

/// Sends the poses drawn of the car under `path` as columns on the `step` and `sim_time`
/// timelines: one call per part for the lot.
pub fn send(
    rec: &rerun::RecordingStream,
    path: &str,
    drawn: &[(Pose, Shapes)],
) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    if drawn.is_empty() {
        return Ok(());
    }
    let indexes = [
        rerun::TimeColumn::new_sequence("step", drawn.iter().map(|(p, _)| p.step as i64)),
        rerun::TimeColumn::new_duration_secs("sim_time", drawn.iter().map(|(p, _)| p.t_s)),
    ];
    let rows = drawn.len();
    let each = |n: usize| std::iter::repeat_n(n, rows);
    let shapes = || drawn.iter().map(|(_, s)| s);
    let body = rerun::Boxes3D::update_fields()
        .with_centers(shapes().map(|s| s.body_centre))
        .with_quaternions(shapes().map(|s| rerun::Quaternion::from_xyzw(s.body_rotation)))
        .columns(each(1))?;
    rec.send_columns(format!("{path}/body"), indexes.clone(), body)?;
    let wheels = rerun::Cylinders3D::update_fields()
        .with_centers(shapes().flat_map(|s| s.wheels))
        .with_colors(shapes().flat_map(|s| s.wheel_colours.map(colour)))
        .columns(each(4))?;
    rec.send_columns(format!("{path}/wheels"), indexes.clone(), wheels)?;
    let force = rerun::Arrows3D::update_fields()
        .with_vectors(shapes().flat_map(|s| s.arrows))
        .with_origins(shapes().flat_map(|s| s.struts))
        .with_colors(shapes().flat_map(|s| s.arrow_colours.map(colour)))
        .columns(each(4))?;
    rec.send_columns(format!("{path}/force"), indexes.clone(), force)?;
    let road = format!("{path}/road");
    // Each pose moves the last strips drawn back under the car.
    let shift = rerun::Transform3D::update_fields()
        .with_many_translation(shapes().map(|s| [s.road_shift_m, 0.0, 0.0]))
        .columns(each(1))?;
    rec.send_columns(road.as_str(), indexes, shift)?;
    let drawn: Vec<_> = drawn.iter().filter(|(_, s)| s.road.is_some()).collect();
    if drawn.is_empty() {
        return Ok(());
    }
    let indexes = [
        rerun::TimeColumn::new_sequence("step", drawn.iter().map(|(p, _)| p.step as i64)),
        rerun::TimeColumn::new_duration_secs("sim_time", drawn.iter().map(|(p, _)| p.t_s)),
    ];
    let strips = rerun::LineStrips3D::update_fields()
        .with_strips(
            drawn
                .iter()
                .flat_map(|(_, s)| s.road.iter().flatten().cloned()),
        )
        .columns(std::iter::repeat_n(2, drawn.len()))?;
    rec.send_columns(road.as_str(), indexes, strips)?;
    Ok(())
}
