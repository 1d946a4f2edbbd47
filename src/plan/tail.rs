//! The tail of a closed-loop inspection (`surfmap simulate inspect --tail-at N`): which
//! inspectable structure surfels are *not* confident and correct after N views, and why.
//!
//! Each inspectable surfel (see [`super::inspect`]) falls in one [`TailKind`] by what the map holds
//! for it against its true class: confident and correct (the goal), confident (p ≥ `confident`)
//! but wrong, wrong and unsure, right but unsure, or not observed. For every surfel the
//! diagnosis records what the map knows (frames fused, best incidence and distance, the
//! probability of the true class), what the flown views saw of it by ray casts — inside the
//! working range (the planner's [`super::model::WorkingRange`]) and at oblique incidence beyond it up to
//! the fusion limit (the map fuses pixels up to `FusionRule::max_incidence_deg`, 75°) — where it
//! lies on the structure (a class boundary: a neighbour on the grid within 1.5 cells has another
//! true class; an edge of the structure: fewer than the 8 grid neighbours of its own face
//! within 1.5 cells), and what the planner could still do: how many feasible views of the
//! candidate library see it within the working range, how many of them are not yet flown, and
//! the best probability the measured observation model gives one such view of leaving an
//! uninformed surfel of its class confident and correct ([`super::belief::Channel::confident_alone`]).
//! Distances in metres, angles in degrees, positions in the robot base frame.

use nalgebra::Isometry3;
use rayon::prelude::*;
use serde::Serialize;

use super::candidates::CandidateLibrary;
use super::edges::neighbour_counts;
use super::from_map::matching_surfel;
use super::inspect::{same_view, InspectWorld};
use super::model::{ObservationModel, WorkingRange};
use super::visibility::{visible_surfels, VisibilityRules};
use crate::map::SurfelMap;

/// What the map holds for an inspectable surfel, against its true class.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TailKind {
    /// Most probable class true, with probability ≥ the confident threshold (the goal).
    ConfidentCorrect,
    /// Most probable class wrong, with probability ≥ the threshold.
    ConfidentWrong,
    /// Most probable class wrong, below the threshold.
    WrongUnsure,
    /// Most probable class true, below the threshold.
    RightUnsure,
    /// No map surfel stands for it.
    Unobserved,
}

impl TailKind {
    /// Every kind, in table order.
    pub const ALL: [TailKind; 5] = [
        TailKind::ConfidentCorrect,
        TailKind::ConfidentWrong,
        TailKind::WrongUnsure,
        TailKind::RightUnsure,
        TailKind::Unobserved,
    ];

    /// The kind of a surfel whose map posterior is `posterior` (`None`: unobserved) and whose
    /// true class is `truth`, at the confidence threshold `confident`.
    pub fn of(posterior: Option<&[f64]>, truth: usize, confident: f64) -> TailKind {
        let Some(p) = posterior else {
            return TailKind::Unobserved;
        };
        let best = crate::classify::argmax(p);
        match (best == truth, p[best] >= confident) {
            (true, true) => TailKind::ConfidentCorrect,
            (false, true) => TailKind::ConfidentWrong,
            (false, false) => TailKind::WrongUnsure,
            (true, false) => TailKind::RightUnsure,
        }
    }

    /// A short name for tables and the CSV dump.
    pub fn name(self) -> &'static str {
        match self {
            TailKind::ConfidentCorrect => "confident_correct",
            TailKind::ConfidentWrong => "confident_wrong",
            TailKind::WrongUnsure => "wrong_unsure",
            TailKind::RightUnsure => "right_unsure",
            TailKind::Unobserved => "unobserved",
        }
    }
}

/// The diagnosis of one inspectable surfel.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TailSurfel {
    /// Index of the prior surfel.
    pub surfel: usize,
    /// What the map holds against the truth.
    pub kind: TailKind,
    /// True class index.
    pub truth: u8,
    /// The map's most probable class (`None`: unobserved).
    pub map_class: Option<u8>,
    /// The map's probability of the true class (0.25 for 4 classes when unobserved).
    pub p_true: f64,
    /// The map's largest class probability.
    pub p_max: f64,
    /// Frames the map fused into its surfel.
    pub map_frames: u32,
    /// Best (smallest) incidence among the fused pixels, degrees.
    pub map_best_incidence_deg: Option<f64>,
    /// Smallest camera distance among the fused pixels, metres.
    pub map_best_distance_m: Option<f64>,
    /// Flown views that see it within the working range (ray casts).
    pub flown_in_range: u32,
    /// Flown views that see it only beyond the working range's incidence, up to the fusion
    /// limit (distance within the working range).
    pub flown_oblique: u32,
    /// Smallest incidence among the flown views that see it (up to the fusion limit), degrees.
    pub flown_best_incidence_deg: Option<f64>,
    /// A grid neighbour within 1.5 cells has another true class.
    pub class_boundary: bool,
    /// Fewer than 8 grid neighbours of its own face within 1.5 cells
    /// ([`super::surfels::PlanSurfel::edge`], by [`super::edges::face_edges`]).
    pub structure_edge: bool,
    /// Feasible library views that see it within the working range.
    pub library_views: u32,
    /// Of those, the ones not yet flown.
    pub library_unflown: u32,
    /// The best `confident_alone` of the model over the unflown library views that see it.
    pub best_confident_alone: f64,
}

/// Diagnose every inspectable surfel of `world` for the map `map` after the views `flown`, with
/// the candidate `library` the planner had and its observation `model` (see the module doc).
/// `fusion_max_incidence_deg` is the map's limit (`FusionRule::max_incidence_deg`).
pub fn diagnose(
    world: &InspectWorld,
    map: &SurfelMap,
    flown: &[Isometry3<f64>],
    library: &CandidateLibrary,
    model: &ObservationModel,
    confident: f64,
    fusion_max_incidence_deg: f64,
) -> Vec<TailSurfel> {
    let surfels = &world.prior.surfels.surfels;
    let n = surfels.len();
    let range = world.rules.range;
    // What the flown views see of each surfel, up to the fusion limit.
    let wide = VisibilityRules {
        range: WorkingRange {
            max_incidence_deg: fusion_max_incidence_deg,
            ..range
        },
        ..world.rules
    };
    let mut in_range = vec![0u32; n];
    let mut oblique = vec![0u32; n];
    let mut best_inc = vec![f64::INFINITY; n];
    for pose in flown {
        for v in visible_surfels(pose, surfels, &world.sensor, &world.occluder, &wide) {
            if v.incidence_deg <= range.max_incidence_deg {
                in_range[v.surfel] += 1;
            } else {
                oblique[v.surfel] += 1;
            }
            best_inc[v.surfel] = best_inc[v.surfel].min(v.incidence_deg);
        }
    }
    let mut lib_views = vec![0u32; n];
    let mut lib_unflown = vec![0u32; n];
    let mut best_alone = vec![0.0f64; n];
    for c in &library.views {
        let unflown = !flown
            .iter()
            .any(|f| same_view(f, &c.reached.camera_to_base));
        for v in &c.seen {
            lib_views[v.surfel] += 1;
            if unflown {
                lib_unflown[v.surfel] += 1;
                let t = world.prior.truth[v.surfel] as usize;
                let a = model
                    .channel(v.distance_m, v.incidence_deg, surfels[v.surfel].edge)
                    .confident_alone(t, confident);
                best_alone[v.surfel] = best_alone[v.surfel].max(a);
            }
        }
    }
    let cell = world.prior.surfels.cell_m;
    let k = map.class_count();
    let truths = &world.prior.truth;
    let other_class_neighbours = neighbour_counts(surfels, cell, |i, j| {
        truths[j] != truths[i] && surfels[j].normal.dot(&surfels[i].normal) > 0.5
    });
    (0..n)
        .into_par_iter()
        .filter(|&i| world.inspectable[i])
        .map(|i| {
            let s = &surfels[i];
            let truth = world.prior.truth[i];
            let boundary = other_class_neighbours[i] > 0;
            let m = matching_surfel(map, &s.position, &s.normal);
            let post = m.map(|m| map.posterior_vec(m));
            let kind = TailKind::of(post.as_deref(), truth as usize, confident);
            let (map_class, p_true, p_max) = match &post {
                Some(p) => {
                    let b = crate::classify::argmax(p);
                    (Some(b as u8), p[truth as usize], p[b])
                }
                None => (None, 1.0 / k as f64, 1.0 / k as f64),
            };
            let ms = m.map(|m| &map.surfels()[m]);
            TailSurfel {
                surfel: i,
                kind,
                truth,
                map_class,
                p_true,
                p_max,
                map_frames: ms.map_or(0, |s| s.frames),
                map_best_incidence_deg: ms.map(|s| {
                    (s.best_cos_incidence as f64)
                        .clamp(-1.0, 1.0)
                        .acos()
                        .to_degrees()
                }),
                map_best_distance_m: ms.map(|s| s.best_distance_m as f64),
                flown_in_range: in_range[i],
                flown_oblique: oblique[i],
                flown_best_incidence_deg: best_inc[i].is_finite().then_some(best_inc[i]),
                class_boundary: boundary,
                structure_edge: s.edge,
                library_views: lib_views[i],
                library_unflown: lib_unflown[i],
                best_confident_alone: best_alone[i],
            }
        })
        .collect()
}

/// Where the planner's expected gain comes from: for the unflown library views with the best
/// gain, the expected entropy reduction (bits, [`super::belief::expected_information_gain`]
/// through the measured model, the map's posteriors as beliefs, as the planner sums it for a
/// first pick) split by the kind of the surfels it falls on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GainSplit {
    /// Views summed (the best `top` by gain).
    pub views: usize,
    /// Mean total gain of those views, bits.
    pub mean_gain_bits: f64,
    /// Mean gain per kind, bits, in [`TailKind::ALL`] order.
    pub by_kind_bits: [f64; 5],
    /// Mean gain on the surfels at an edge of the structure ([`super::surfels::PlanSurfel::edge`]),
    /// bits.
    pub edge_bits: f64,
}

/// The [`GainSplit`] of the `top` best unflown library views for the diagnosis `diag` of the
/// map `map` (see [`diagnose`]).
pub fn gain_split(
    world: &InspectWorld,
    map: &SurfelMap,
    diag: &[TailSurfel],
    flown: &[Isometry3<f64>],
    library: &CandidateLibrary,
    model: &ObservationModel,
    top: usize,
) -> GainSplit {
    let surfels = &world.prior.surfels.surfels;
    let k = map.class_count();
    let mut kind = vec![None; surfels.len()];
    for d in diag {
        kind[d.surfel] = Some(d.kind);
    }
    let belief: Vec<Vec<f64>> = surfels
        .par_iter()
        .map(|s| match matching_surfel(map, &s.position, &s.normal) {
            Some(m) => map.posterior_vec(m),
            None => vec![1.0 / k as f64; k],
        })
        .collect();
    let mut per_view: Vec<(f64, [f64; 5], f64)> = library
        .views
        .par_iter()
        .filter(|c| {
            !flown
                .iter()
                .any(|f| same_view(f, &c.reached.camera_to_base))
        })
        .map(|c| {
            let mut split = [0.0; 5];
            let mut total = 0.0;
            let mut edge = 0.0;
            for v in &c.seen {
                let g = super::belief::expected_information_gain(
                    &belief[v.surfel],
                    model.channel(v.distance_m, v.incidence_deg, surfels[v.surfel].edge),
                );
                total += g;
                if surfels[v.surfel].edge {
                    edge += g;
                }
                if let Some(kd) = kind[v.surfel] {
                    split[TailKind::ALL.iter().position(|&x| x == kd).unwrap_or(0)] += g;
                }
            }
            (total, split, edge)
        })
        .collect();
    per_view.sort_by(|a, b| b.0.total_cmp(&a.0));
    per_view.truncate(top);
    let n = per_view.len().max(1) as f64;
    let mut by_kind_bits = [0.0; 5];
    for (_, s, _) in &per_view {
        for (a, b) in by_kind_bits.iter_mut().zip(s) {
            *a += b / n;
        }
    }
    GainSplit {
        views: per_view.len(),
        mean_gain_bits: per_view.iter().map(|x| x.0).sum::<f64>() / n,
        by_kind_bits,
        edge_bits: per_view.iter().map(|x| x.2).sum::<f64>() / n,
    }
}

impl GainSplit {
    /// One readable line.
    pub fn line(&self) -> String {
        let parts: Vec<String> = TailKind::ALL
            .iter()
            .zip(&self.by_kind_bits)
            .map(|(k, g)| format!("{} {g:.1}", k.name()))
            .collect();
        format!(
            "best {} unflown library views: mean expected gain {:.1} bits, from {}; {:.1} bits at structure edges",
            self.views,
            self.mean_gain_bits,
            parts.join(", "),
            self.edge_bits
        )
    }
}

/// One row of the summary table: the surfels of one kind.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TailRow {
    /// The kind (`None`: all inspectable surfels).
    pub kind: Option<TailKind>,
    /// Surfels of the kind.
    pub count: usize,
    /// Share of the inspectable surfels, 0–1.
    pub share: f64,
    /// Mean frames fused by the map.
    pub mean_frames: f64,
    /// Mean flown views seeing it within the working range.
    pub mean_in_range: f64,
    /// Mean flown views seeing it only obliquely (45° to the fusion limit).
    pub mean_oblique: f64,
    /// Share seen by no flown view within the working range but by some obliquely.
    pub only_oblique: f64,
    /// Share fused from exactly one frame.
    pub one_frame: f64,
    /// Share at a class boundary.
    pub class_boundary: f64,
    /// Share at an edge of the structure.
    pub structure_edge: f64,
    /// Share seen within the working range by some feasible library view not yet flown.
    pub has_unflown_view: f64,
    /// Mean best `confident_alone` over the unflown library views.
    pub mean_best_confident_alone: f64,
    /// Mean probability of the true class in the map.
    pub mean_p_true: f64,
}

/// The summary table of a diagnosis: one row for all surfels, then one per kind.
pub fn summarise(diag: &[TailSurfel]) -> Vec<TailRow> {
    let total = diag.len().max(1) as f64;
    let row = |kind: Option<TailKind>| {
        let sel: Vec<&TailSurfel> = diag
            .iter()
            .filter(|d| kind.is_none_or(|k| d.kind == k))
            .collect();
        let n = sel.len();
        let mean = |f: &dyn Fn(&TailSurfel) -> f64| {
            if n == 0 {
                0.0
            } else {
                sel.iter().map(|d| f(d)).sum::<f64>() / n as f64
            }
        };
        TailRow {
            kind,
            count: n,
            share: n as f64 / total,
            mean_frames: mean(&|d| d.map_frames as f64),
            mean_in_range: mean(&|d| d.flown_in_range as f64),
            mean_oblique: mean(&|d| d.flown_oblique as f64),
            only_oblique: mean(&|d| (d.flown_in_range == 0 && d.flown_oblique > 0) as u8 as f64),
            one_frame: mean(&|d| (d.map_frames == 1) as u8 as f64),
            class_boundary: mean(&|d| d.class_boundary as u8 as f64),
            structure_edge: mean(&|d| d.structure_edge as u8 as f64),
            has_unflown_view: mean(&|d| (d.library_unflown > 0) as u8 as f64),
            mean_best_confident_alone: mean(&|d| d.best_confident_alone),
            mean_p_true: mean(&|d| d.p_true),
        }
    };
    std::iter::once(row(None))
        .chain(TailKind::ALL.iter().map(|&k| row(Some(k))))
        .collect()
}

/// The summary as a text table (percentages of each kind's surfels).
pub fn format_summary(rows: &[TailRow]) -> String {
    let mut s = String::from(
        "kind               surfels  share  frames  in-range  oblique  only-obl  1-frame  boundary  edge   unflown-view  best-alone  p(true)\n",
    );
    for r in rows {
        s.push_str(&format!(
            "{:<18} {:>7} {:>5.1}% {:>7.2} {:>9.2} {:>8.2} {:>8.1}% {:>7.1}% {:>8.1}% {:>5.1}% {:>12.1}% {:>10.2} {:>8.3}\n",
            r.kind.map_or("all inspectable", |k| k.name()),
            r.count,
            100.0 * r.share,
            r.mean_frames,
            r.mean_in_range,
            r.mean_oblique,
            100.0 * r.only_oblique,
            100.0 * r.one_frame,
            100.0 * r.class_boundary,
            100.0 * r.structure_edge,
            100.0 * r.has_unflown_view,
            r.mean_best_confident_alone,
            r.mean_p_true,
        ));
    }
    s
}

/// The per-surfel dump as CSV (one header line, one line per surfel).
pub fn to_csv(world: &InspectWorld, diag: &[TailSurfel]) -> String {
    let opt = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.4}"));
    let mut s = String::from(
        "surfel,x,y,z,kind,truth,map_class,p_true,p_max,map_frames,map_best_incidence_deg,map_best_distance_m,flown_in_range,flown_oblique,flown_best_incidence_deg,class_boundary,structure_edge,library_views,library_unflown,best_confident_alone\n",
    );
    for d in diag {
        let p = world.prior.surfels.surfels[d.surfel].position;
        s.push_str(&format!(
            "{},{:.4},{:.4},{:.4},{},{},{},{:.5},{:.5},{},{},{},{},{},{},{},{},{},{},{:.4}\n",
            d.surfel,
            p.x,
            p.y,
            p.z,
            d.kind.name(),
            d.truth,
            d.map_class.map_or(String::new(), |c| c.to_string()),
            d.p_true,
            d.p_max,
            d.map_frames,
            opt(d.map_best_incidence_deg),
            opt(d.map_best_distance_m),
            d.flown_in_range,
            d.flown_oblique,
            opt(d.flown_best_incidence_deg),
            d.class_boundary as u8,
            d.structure_edge as u8,
            d.library_views,
            d.library_unflown,
            d.best_confident_alone,
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_by_truth_and_threshold() {
        let c = 0.9;
        assert_eq!(
            TailKind::of(Some(&[0.95, 0.05]), 0, c),
            TailKind::ConfidentCorrect
        );
        assert_eq!(
            TailKind::of(Some(&[0.95, 0.05]), 1, c),
            TailKind::ConfidentWrong
        );
        assert_eq!(TailKind::of(Some(&[0.6, 0.4]), 1, c), TailKind::WrongUnsure);
        assert_eq!(TailKind::of(Some(&[0.6, 0.4]), 0, c), TailKind::RightUnsure);
        assert_eq!(
            TailKind::of(Some(&[0.9, 0.1]), 0, c),
            TailKind::ConfidentCorrect
        );
        assert_eq!(TailKind::of(None, 0, c), TailKind::Unobserved);
    }

    fn surfel(kind: TailKind, frames: u32, in_range: u32, oblique: u32) -> TailSurfel {
        TailSurfel {
            surfel: 0,
            kind,
            truth: 0,
            map_class: Some(0),
            p_true: 0.5,
            p_max: 0.5,
            map_frames: frames,
            map_best_incidence_deg: None,
            map_best_distance_m: None,
            flown_in_range: in_range,
            flown_oblique: oblique,
            flown_best_incidence_deg: None,
            class_boundary: frames == 1,
            structure_edge: false,
            library_views: 0,
            library_unflown: in_range,
            best_confident_alone: 0.5,
        }
    }

    #[test]
    fn summary_shares_by_hand() {
        let d = vec![
            surfel(TailKind::ConfidentCorrect, 3, 3, 0),
            surfel(TailKind::RightUnsure, 1, 0, 2),
            surfel(TailKind::RightUnsure, 2, 1, 1),
            surfel(TailKind::Unobserved, 0, 0, 0),
        ];
        let rows = summarise(&d);
        assert_eq!(rows.len(), 6);
        assert_eq!((rows[0].kind, rows[0].count), (None, 4));
        assert!((rows[0].mean_frames - 1.5).abs() < 1e-12);
        let ru = &rows[4];
        assert_eq!((ru.kind, ru.count), (Some(TailKind::RightUnsure), 2));
        assert!((ru.share - 0.5).abs() < 1e-12);
        assert!((ru.only_oblique - 0.5).abs() < 1e-12);
        assert!((ru.one_frame - 0.5).abs() < 1e-12);
        assert!((ru.class_boundary - 0.5).abs() < 1e-12);
        assert!((ru.has_unflown_view - 0.5).abs() < 1e-12);
        assert!((ru.mean_oblique - 1.5).abs() < 1e-12);
        assert_eq!(rows[2].count, 0);
        assert_eq!(rows[2].mean_frames, 0.0);
        assert!(format_summary(&rows).contains("right_unsure"));
    }
}
