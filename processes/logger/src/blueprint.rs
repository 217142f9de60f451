//! The recording's default layout (its blueprint: the car in 3D first, then the time-series
//! panels) and the colour key beside it.

use rerun::blueprint::{
    Blueprint, BlueprintPanel, ContainerLike, Horizontal, SelectionPanel, Spatial2DView,
    Spatial3DView, TextDocumentView, TextLogView, TimePanel, TimeSeriesView, Vertical,
};
use rerun::external::re_sdk_types::blueprint::archetypes::PlotLegend;
use rerun::{RecordingStream, RecordingStreamBuilder};

use crate::recorder::SPECTRA;
use crate::scene::{CAR, CarView};
use crate::series::{EVENTS, PANELS, PASSIVE, entities};

/// The default layout: the car in 3D first (with the event log under it), then one time-series
/// panel per group of quantities, each overlaying every run of the recording. In a comparison the
/// per-corner quantities get a panel for the front corners and one for the rear (four series of
/// each car rather than eight), the active car's current, force and road only, and the frequency
/// picture.
pub fn blueprint(prefixes: &[&str], car: Option<&CarView>) -> Layout {
    let mut legends: Vec<(String, PlotLegend)> = Vec::new();
    // A legend inside a plot hides some of it, and in a small panel most of it: the colours are
    // the same in every panel, so one key panel ([`KEY`]) says them and the plots show no legend
    // (a series' name is still shown on hover).
    let mut no_legend = |view: TimeSeriesView| -> ContainerLike {
        let view: ContainerLike = view.into();
        if let ContainerLike::View(v) = &view {
            let hidden = PlotLegend::new().with_visible(false);
            legends.push((format!("{}/PlotLegend", v.blueprint_path()), hidden));
        }
        view
    };
    let join = |prefix: &str, path: &str| {
        if prefix.is_empty() {
            format!("/{path}")
        } else {
            format!("/{prefix}/{path}")
        }
    };
    let comparing = prefixes.len() > 1;
    let entities = entities();
    let mut panels: Vec<ContainerLike> = Vec::new();
    for p in &PANELS {
        let runs: Vec<&str> = prefixes
            .iter()
            .copied()
            .filter(|r| !(comparing && p.active_only && *r == PASSIVE))
            .collect();
        let contents: Vec<String> = runs
            .iter()
            .flat_map(|r| p.paths.iter().map(|path| format!("+ {}/**", join(r, path))))
            .collect();
        if !p.is_split(comparing) {
            let view = TimeSeriesView::new(p.title)
                .with_origin("/")
                .with_contents(contents);
            panels.push(no_legend(view));
            continue;
        }
        for (half, visible) in [
            ("front", [true, true, false, false]),
            ("rear", [false, false, true, true]),
        ] {
            let mut view = TimeSeriesView::new(format!("{} {half}", p.title))
                .with_origin("/")
                .with_contents(contents.clone());
            for e in entities
                .iter()
                .filter(|e| p.paths.iter().any(|q| e.path.starts_with(q)))
            {
                for r in &runs {
                    view = view.with_override(
                        join(r, &e.path),
                        &rerun::SeriesLines::new().with_visible_series(visible),
                    );
                }
            }
            panels.push(no_legend(view));
        }
    }
    if comparing {
        // A comparison: its frequency picture (psd.png, logged when the seeds are done).
        panels.push(
            Spatial2DView::new("Spectra")
                .with_origin(format!("/{SPECTRA}"))
                .into(),
        );
    }
    let events: Vec<String> = prefixes
        .iter()
        .map(|r| format!("+ {}/**", join(r, EVENTS)))
        .collect();
    let events = TextLogView::new("Events")
        .with_origin("/")
        .with_contents(events);
    let key = TextDocumentView::new("Colours").with_origin(format!("/{KEY}"));
    let grid = rows(panels, 3);
    let root: ContainerLike = match car {
        Some(car) => {
            let cars: Vec<String> = prefixes
                .iter()
                .map(|r| format!("+ {}/**", join(r, CAR)))
                .collect();
            let view = Spatial3DView::new(car.title())
                .with_origin("/")
                .with_contents(cars);
            let left = Vertical::new([view.into(), key.into(), events.into()])
                .with_row_shares([3.0, 0.7, 1.0]);
            Horizontal::new([left.into(), grid])
                .with_column_shares([1.0, 1.3])
                .into()
        }
        None => {
            let under = Horizontal::new([key.into(), events.into()]);
            Vertical::new([grid, under.into()])
                .with_row_shares([4.0, 1.0])
                .into()
        }
    };
    use rerun::blueprint::components::{PanelState, PlayState};
    // Opened on a finished file, the cursor follows to the end, so every panel shows the run.
    // The side panels (blueprint, selection) and the streams under the timeline start
    // collapsed: the views get the window, and each panel opens with a click.
    let blueprint = Blueprint::new(root)
        .with_auto_views(false)
        .with_time_panel(
            TimePanel::new()
                .with_state(PanelState::Collapsed)
                .with_timeline("sim_time")
                .with_play_state(PlayState::Following),
        )
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed));
    Layout { blueprint, legends }
}

/// `panels` in rows of at most `columns`, as even as can be (8 panels: 3, 3, 2): a row with fewer
/// panels spreads them over its width, so no cell of the layout is left empty (a grid of 8 in
/// 3 columns leaves one).
fn rows(mut panels: Vec<ContainerLike>, columns: usize) -> ContainerLike {
    let out: Vec<ContainerLike> = row_sizes(panels.len(), columns)
        .into_iter()
        .map(|take| Horizontal::new(panels.drain(..take).collect::<Vec<_>>()).into())
        .collect();
    Vertical::new(out).into()
}

/// How many of `n` panels each row of [`rows`] holds: as few rows as `columns` allow, the first
/// ones one more where they cannot all be equal.
fn row_sizes(n: usize, columns: usize) -> Vec<usize> {
    let count = n.div_ceil(columns.max(1)).max(1);
    (0..count)
        .map(|r| n / count + usize::from(r < n % count))
        .collect()
}

/// Entity path of the colour key (a text document).
pub const KEY: &str = "key";

/// The colour key of a recording: the same colours in every panel.
pub fn key(comparing: bool, car: Option<&CarView>) -> String {
    use crate::series::{BODY_COLOUR_NAMES, CORNER_COLOUR_NAMES};
    let corners: Vec<String> = ["FL", "FR", "RL", "RR"]
        .iter()
        .zip(CORNER_COLOUR_NAMES)
        .map(|(c, n)| format!("{c} {n}"))
        .collect();
    let body: Vec<String> = ["heave", "pitch", "roll"]
        .iter()
        .zip(BODY_COLOUR_NAMES)
        .map(|(q, n)| format!("{q} {n}"))
        .collect();
    let mut text = format!(
        "**Corners:** {}; a current command lighter than the current. **Body:** {}.",
        corners.join(", "),
        body.join(", ")
    );
    if comparing {
        text.push_str(" **Passive car:** grey; the active car in colour.");
    }
    if car.is_some() {
        text.push_str(
            " **3D:** force arrows green (up on the body) and magenta (down), full length at \
             the current limit; a red wheel has left the road.",
        );
    }
    text.push_str(" Hover a line for its name.");
    text
}

/// The default layout: the blueprint and each time-series view's legend settings, which the
/// blueprint builder of Rerun's Rust SDK (0.36) cannot set.
pub struct Layout {
    /// The blueprint.
    pub blueprint: Blueprint,
    /// Blueprint entity path of a view's legend property (`view/<id>/PlotLegend`) and its value.
    pub legends: Vec<(String, PlotLegend)>,
}

impl Layout {
    /// Sends the layout to `rec`: the blueprint rendered to messages through a memory stream,
    /// the legend settings added to the same blueprint store, then the activation.
    pub(crate) fn send(
        self,
        rec: &RecordingStream,
    ) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        use rerun::blueprint::BlueprintActivation;
        use rerun::log::{Chunk, LogMsg};
        let (memory, storage) = RecordingStreamBuilder::new("emsus").memory()?;
        self.blueprint
            .send(&memory, BlueprintActivation::default())?;
        memory.flush_blocking()?;
        let mut activation = None;
        let mut msgs = Vec::new();
        for msg in storage.take() {
            match msg {
                LogMsg::BlueprintActivationCommand(cmd) => activation = Some(cmd),
                m if m.store_id().kind() == rerun::StoreKind::Blueprint => msgs.push(m),
                _ => {}
            }
        }
        let activation = activation.ok_or("the blueprint was not rendered")?;
        let time = [(rerun::time::Timeline::new_sequence("blueprint"), 0i64)];
        for (path, legend) in &self.legends {
            let chunk = Chunk::builder(path.as_str())
                .with_archetype_auto_row(time, legend)
                .build()?;
            msgs.push(LogMsg::ArrowMsg(
                activation.blueprint_id.clone(),
                chunk.to_arrow_msg()?,
            ));
        }
        rec.send_blueprint(msgs, activation);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::series::PANELS;

    #[test]
    fn rows_hold_every_panel_leave_no_cell_empty_and_differ_by_one_at_most() {
        for n in 1..=20 {
            let sizes = row_sizes(n, 3);
            assert_eq!(sizes.iter().sum::<usize>(), n, "{n}: {sizes:?}");
            let (lo, hi) = (sizes.iter().min(), sizes.iter().max());
            assert!(
                hi.zip(lo)
                    .is_some_and(|(h, l)| h - l <= 1 && *h <= 3 && *l >= 1),
                "{n}: {sizes:?}"
            );
        }
        assert_eq!(row_sizes(8, 3), [3, 3, 2]);
        assert_eq!(row_sizes(11, 3), [3, 3, 3, 2]);
    }

    #[test]
    fn panel_titles_are_short_enough_to_read_in_a_small_panel() {
        for p in &PANELS {
            for comparing in [false, true] {
                let longest = p.title.len()
                    + if p.is_split(comparing) {
                        " front".len()
                    } else {
                        0
                    };
                assert!(longest <= 20, "{}: {longest} characters", p.title);
            }
        }
        // Eight series of one car (the current and its command per corner) are split.
        let current = PANELS
            .iter()
            .find(|p| p.paths == ["current"])
            .expect("current");
        assert!(current.is_split(false));
    }
}
