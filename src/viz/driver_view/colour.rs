//! Colours of the driver's view, exact so tests (and screenshot checks) can look for them.

use crate::viz::Rgb;

/// Background (thesis: black).
pub const BACKGROUND: Rgb = [0, 0, 0];
/// Frame around the view (lets a screenshot find it).
pub const BORDER: Rgb = [70, 70, 200];
/// The path.
pub const PATH: Rgb = [255, 255, 255];
/// Rover, carrot circle and breadcrumbs (thesis: red).
pub const ROVER: Rgb = [255, 0, 0];
/// Heading tick.
pub const HEADING: Rgb = [0, 220, 0];
/// Slip vector.
pub const SLIP: Rgb = [255, 255, 0];
/// The yard's outline (the terrain's extent).
pub const YARD: Rgb = [90, 150, 90];
/// The scale bar and its length.
pub const SCALE: Rgb = [200, 200, 200];
/// The proposed path switch: its path and its label.
pub const PROPOSAL: Rgb = [0, 200, 255];
/// The readout panel's background (right of the map).
pub const PANEL: Rgb = [24, 24, 32];
/// The readout's text.
pub const TEXT: Rgb = [235, 235, 235];
/// Headings in the readout ("soil").
pub const HEADING_TEXT: Rgb = [150, 150, 170];
