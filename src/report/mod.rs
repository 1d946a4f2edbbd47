//! The self-contained HTML inspection report for maintenance planners (`surfmap report`): one file
//! that opens without network access and shows the summary of the fused runs, the area per surface
//! type (table and bar chart), an interactive WebGL view of the surfels, pictures of the main views
//! in paper 1's colours, where to look next (uncertain regions, planned views) and provenance.
//!
//! The page is built from a plain [`ReportData`] ([`data`]); [`render_html`] turns it into text
//! and [`write_report`] writes it atomically. Areas in m², positions in metres in the map frame.

pub mod chart;
pub mod data;
pub mod decimate;
pub mod encode;
pub mod from_map;
pub mod html;
pub mod reflectance;
pub mod regions;
pub mod views;

use std::path::Path;

pub use data::{
    ClassArea, ClassInfo, DisplayPoint, DisplayPoints, LightInfo, ModelInfo, Picture, PlannedView,
    Provenance, ReflectanceStats, ReportData, Run, Summary, UncertainRegion,
};
pub use decimate::{display_indices, display_order, DEFAULT_MAX_DISPLAY_POINTS};
pub use from_map::{report_from_map, MapReportOptions};
pub use html::render_html;
pub use reflectance::reflectance_summary;
pub use regions::{uncertain_regions, RegionSurfel};
pub use views::read_views;

use crate::error::{Error, Result};

/// Check that `data` is consistent (point columns, class indices, PNG pictures).
pub fn validate(data: &ReportData) -> Result<()> {
    data.points.validate()?;
    if data.points.class_count != data.classes.len() {
        return Err(Error::InvalidInput(format!(
            "report: points have {} posteriors but there are {} classes",
            data.points.class_count,
            data.classes.len()
        )));
    }
    for p in &data.pictures {
        if !p.png.starts_with(b"\x89PNG\r\n\x1a\n") {
            return Err(Error::InvalidInput(format!(
                "report picture '{}' is not a PNG file",
                p.title
            )));
        }
    }
    Ok(())
}

/// Validate `data`, render the page and write it to `path` atomically.
pub fn write_report(path: &Path, data: &ReportData) -> Result<()> {
    validate(data)?;
    crate::atomic::write_bytes(path, render_html(data).as_bytes())
}
