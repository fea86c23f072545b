//! Beyond the paper: per-pixel ink-arrival time. The scan says where the ink ends up, so for
//! each inked grid cell the video only has to say *when* it turned dark for good. Each cell fits
//! a single step (light before, dark after) to its dark/light sequence by minimising the frames
//! that disagree — a running prefix sum, O(1) memory per cell — so hands, brushes and shadows
//! that pass over it are outvoted. Strokes are then bursts of arrivals in time.

use serde::{Deserialize, Serialize};

use super::clock::Clock;
use super::grid::{Grid, GridElement, GridMask, GridStroke, side_neighbours};
use super::scan::InkCells;

/// Tunables of the arrival method.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(clippy::struct_excessive_bools)] // independent switches of one rule each, as `--params` sets them
pub struct ArrivalParams {
    /// A cell is dark when it is this share darker than its own bare paper (0–1) at most:
    /// sensor noise and paper fibre move a cell by a few percent, dark ink by most of it…
    pub dark_fraction: f32,
    /// …or by this share of the darkening the scan shows there, where that is less (a pale
    /// wash): half, so a wash the camera renders paler than the scanner is still seen…
    pub dark_share: f32,
    /// …but never by less than this (0–1): the noise of one cell in a compressed frame.
    pub min_dark: f32,
    /// A cell's own bare level is the mean of its first this many light, unoccluded readings.
    pub base_frames: u8,
    /// A cell whose paper light (relative to the frame's) falls under this share of its own
    /// usual light is in deep shade, under the hand or the arm, and its reading says nothing
    /// (0–1; 0: off). A hand over a cell measured 0.58. A light sleeve wider than the light
    /// estimate's window (issue 16's arm preset: a shirt up to 0.85 of the paper's grey, tinted
    /// ±5 %, so at most 0.89: 0.01 under this) pulls the estimate down to itself, so the cells
    /// under it read as bare paper; at 0.75 they did (arm-8: 0.27 of the truth arrivals in
    /// their interval; 0.96 at 0.9). Over the stage harness's 50 runs 0.9 times the intervals
    /// better (mean 0.954 → 0.973).
    pub shade_ratio: f32,
    /// The frame's paper level is the median over every this-many-th bare cell: a few
    /// thousand of them, enough for a median and cheap per frame.
    pub level_sample_step: usize,
    /// Arrivals further apart than this (s) start a new stroke: a brush lift within a stroke
    /// is shorter, the trip to the ink dish between elements is over a second.
    pub stroke_gap_s: f64,
    /// A frame counts toward a stroke when at least this share of the ink arrives in it…
    pub min_burst_fraction: f64,
    /// …and this many cells.
    pub min_burst_cells: usize,
    /// A burst is split where, for longer than a stroke gap, no front arrives: a front being at
    /// least this many 8-adjacent cells arriving within [`Self::front_s`] of their neighbours
    /// (0: off). A loaded brush goes straight on from one element to the next, and the shade
    /// of the hand coming dates a few of the next one's cells early, a few a frame, so the
    /// burst count never sees the gap; the brush itself lays fronts. Measured over the stage
    /// harness's 45 runs and 15 loaded ones (orchid, bamboo, calligraphy, flower, wet at seeds
    /// 1–3), with fronts 0.1 s apart: at 10 cells loaded recall rose on 6 runs (mean 0.400 →
    /// 0.433), at 20 on 7 (mean 0.451), none fell, and no ordinary run moved by more than 0.01;
    /// at 40 two ordinary runs held a stroke under 0.95 whole. The crossing's reach is
    /// [`Self::crossing_max_run`]: at 12 cells drift-3's stem, quiet while it crossed two older
    /// leaves, came out in two (a stroke 0.762 whole); at 24 and 36 nothing split that should not.
    pub front_cells: usize,
    /// Seconds between neighbouring cells' arrivals within one front. Measured as above, with
    /// fronts of 20 cells: loaded recall's mean is 0.460 at 0.05 (8 runs up), 0.451 at 0.1 and
    /// 0.424 at 0.2 (4 up) and 0.400 at 0.3 (no gain); the ordinary runs are the same at all four.
    pub front_s: f64,
    /// Strokes smaller than this share of the ink are noise, folded into neighbours.
    pub min_stroke_fraction: f64,
    /// A cell's arrival is trusted when, after it, dark readings outnumber light ones by this
    /// share of the readings counted (0–1); ink that never settles dark is not timed.
    pub reliable_margin: f64,
    /// A stroke's last frame is this quantile of its cells' arrivals (0–1), so a tapering tip
    /// that arrives a cell at a time still counts while a stray late cell does not.
    pub tail_quantile: f64,
    /// Cells arriving up to this many stroke gaps after a burst still date its end.
    pub tail_slack_gaps: f64,
    /// A stroke starts and ends at the centroids of its earliest and latest cells, this share
    /// of them (0–1).
    pub end_share: f64,
    /// Merge consecutive strokes into one element (two-stroke leaves)…
    pub merge: bool,
    /// …when the second starts within this many seconds of the first ending (a lift of the
    /// brush; a trip to the ink dish between elements is longer or leaves the spot)…
    pub merge_gap_s: f64,
    /// …with the hand near the first's end for at least this share of the frames between
    /// them (0–1): measured over the stage harness, 1.0 for every lift within an element and
    /// at most 0.57 between elements, where the hand goes to the dish…
    pub merge_hand_share: f64,
    /// …where the first ended (within this many stroke widths). Measured over the stage
    /// harness's 50 runs (issue 16): strokes that continue one element, soon, touching and with
    /// the hand staying, start up to 7 widths from the first's end once the hand's shade moves
    /// the second's first cells into the first (22 of 26 within 3; with the shade at 0.9, stage
    /// precision is 0.945 at 2 and 0.959 at 3); the one pair of distinct elements meeting so
    /// lay 0.14 widths apart (arm-3), which no reach separates.
    pub merge_reach: f64,
    /// …or, farther than that, within this share of its distance to the first's start (0:
    /// never). Where the arm hid the turn, the second's first cells are first seen while it is
    /// painted, but their interval reaches back into the first, which takes them: the second
    /// then starts farther along. Over `sumie stages --arm`, 9 pairs that were soon, touching
    /// and with the hand staying started more than 3 widths from the first's end, at 0.33–0.46
    /// of their distance to its start, all of them a leaf's two strokes (in the ordinary runs
    /// every such pair is within reach). A stroke from the first's base, as an orchid's next
    /// leaf, gives far above 1. From 0.5 to 1.0 the figures are the same (orchid+arm-2's
    /// precision 0.833 → 1.0); at 0.4 two leaves split again.
    pub merge_end_ratio: f64,
    /// Side of the square cells (grid px) over which occlusion is counted.
    pub occlusion_cell: usize,
    /// More dark bare-paper pixels than this in a cell (or its neighbours) hide the ink there.
    pub occluded_px: u8,
    /// Bare paper for occlusion counting is at least this many cells from the scan's ink (the
    /// video is blurrier than the scan)…
    pub bare_clear_ink: usize,
    /// …and this many from the sheet's edge (edge cells blend paper with the table).
    pub bare_clear_edge: usize,
    /// Older ink an element painted over: at most this share of its brightness before…
    pub darken_ratio: f32,
    /// …and at least this many grey levels darker (on the 0–255 paper-relative scale), its
    /// level in the element's quiet window against the one before. A leaf's base laid over two
    /// older bases darkens a third layer of ink by only 4–6 levels (webcam-2, wet-1, wet-2).
    /// Measured on the stage harness's 45 runs: the runs with a stroke under 0.95 whole are 3
    /// at 8 (webcam-2 0.898, wet-2 0.917, wet-1 0.944), 1 at 6 (wet-2 0.924) and none from 5
    /// down to 2 (worst 0.954), with mean IoU unchanged to within 0.001 and precision 1.000.
    pub darken_levels: f32,
    /// The same for a reading against a settled cell's own level, where a leaf painted over
    /// an older one darkens it again ([`Self::redarken_min_cells`]): one reading is noisier
    /// than a quiet window's level.
    pub redarken_levels: f32,
    /// A leaf laid along an older one hides up to this share of the sheet's width of itself
    /// (~40 mm on a 300 mm sheet): darkened ink is grown from the element this far and no
    /// further…
    pub darken_reach_share: f64,
    /// …but at least this many cells…
    pub darken_reach_min: usize,
    /// …and only when this many cells are darkened (a pale neighbour's flicker is fewer).
    pub darken_min_cells: usize,
    /// A crossing's gap in a later stroke is closed across a run of older ink no longer than
    /// this (cells): the widest leaf crossed at 45°.
    pub crossing_max_run: usize,
    /// A later element cut in pieces by older ink it crossed, wider than it or at a slant, is
    /// closed across it between pieces of at least this many cells (0: off), along lines
    /// within [`Self::crossing_max_run`]… A stroke whose first cells lie just before an older
    /// stem (overlap-3's leaf 14) shows a piece of 5 cells there. Measured on the stage
    /// harness's 45 runs, with the angle below: the runs with a stroke under 0.95 whole went
    /// from 6 to 3 at 2, 3 and 5 cells (overlap-3 0.925 → 0.981, bamboo-3 0.947 → 0.983,
    /// rice-paper-3 0.947 → 0.985), and to 4 at 8; at 1 a lone cell's lines crossed bump-3's
    /// older leaves (mean IoU −0.009).
    pub crossing_piece_cells: usize,
    /// …that cross the older ink's own run at this angle or more (degrees, 0–90): a later
    /// leaf laid along an older one meets it in pieces too, and lines between them run along
    /// it. Measured on the same runs: from 30° to 60° the runs under 0.95 whole are 3 and
    /// mean IoU moves by −0.003 at most (drift-2); at 10° to 25° a line along rice-paper-1's
    /// leaf takes the shared edge the older leaf held (0.954 → 0.948 whole); with no angle
    /// test, lines along the leaves where they meet at the base cost up to 0.021 of mean IoU
    /// (bump-3, drift-1 0.017).
    pub crossing_angle: f64,
    /// How many alternative keyframes to report per element, spread over its window.
    pub keyframe_alternatives: usize,
    /// Ink that no burst reaches — a piece on its own, too small or too slow for a burst (a
    /// signature's stroke of 5–15 mm by 2–3 mm is 10–30 cells over a third of a second) — is
    /// a stroke of its own when it holds at least this many cells (a cell is about 1.3 mm),
    /// timed by its own cells; smaller pieces stay out of the elements.
    pub lone_min_cells: usize,
    /// Keep a cell's first arrival when the step fit dates it later only because the ink dried
    /// lighter (`first_run`, `keep_dark`). Off: on wet-3 it removes a late fragment of dried
    /// bleed (precision 0.833 → 0.909), but under bump's strong light drift it dates ink 100
    /// frames and more before it was painted, which joins bump-1's leaves three to an element
    /// at a 0.9 s stroke gap (5 elements without it, for 7 leaves) and leaves the review no
    /// frame to split them at.
    pub keep_first: bool,
    /// Ink arrives once. A cell first read dark this many unoccluded readings in a row has
    /// arrived…
    pub first_run: u8,
    /// The ink is first seen, ending a cell's arrival interval, at its first reading with
    /// nothing over it that is at least this share as dark as the cell's ink on average after
    /// its arrival (0–1; 0 takes the first dark reading). The brush's handle and the hand's
    /// shade darken the cells ahead of the brush by 0.17–0.27 while they lie over the path's
    /// own ink cells, where no bare paper shows them: on the stage harness's orchid-2 they
    /// ended 277 cells' intervals 16–18 frames before the ink, which then darkened them by 0.8.
    /// Over the harness's 45 runs the share of cells whose truth lies in their interval rose
    /// on the orchids from 0.938–0.963 to 0.979–0.985, and at worst from 0.898 to 0.923 (drift-2); no run fell.
    /// The margin, measured on the same 45 runs: at 0.3 the need (0.24 of an 0.8 ink) meets
    /// the handle's 0.17–0.27 and the worst falls to 0.914 (signed-2 0.981 → 0.945); at 0.7
    /// no run gains more than 0.003. At 0.5 the need (0.4) lies 0.13 above the darkest
    /// handle, and wet ink, which dries by up to a third, is seen as it lands. Only the
    /// interval's end moves: the arrival and the elements are unchanged.
    pub seen_share: f32,
    /// …unless the brush's tip passes over the cell within this long after that reading
    /// (seconds; 0: off): then that reading was a shade ahead of the brush, and the ink is
    /// seen at the first such reading from the tip on. Over pale ink, which darkens its cell by
    /// 0.08–0.27, the hand's shade ahead of the brush reads 0.74–0.88 of the paper: as dark as
    /// the ink or darker, so no share of the ink's darkening tells them apart. On the stage
    /// harness's bump-2 it ended 38 cells' intervals up to 20 frames before the tip laid their
    /// ink. Over the 45 runs the worst share of cells whose truth lies in their interval rose
    /// from 0.987 (bump-2, drift-2) to 0.991 (drift-2; bump-2 0.995), and the median width's
    /// mean from 33.0 to 33.1 frames. The margin: at 0.3 s no run moves; from 0.5 s every
    /// figure is the same but the widths, which at 2 s grow to 37.2 frames on average (webcam-3
    /// 20 → 67) as a later pass of the brush is taken for the tip. Only the interval's end moves.
    pub seen_tip_s: f64,
    /// A reading is the brush's tip over a cell when it is darker than the cell's ink's mean
    /// since its first dark run, and its light under this share of that ink's light (0–1;
    /// 0: off). The tip reads 0.08–0.10 of the paper, 0.1–0.2 of a pale ink's light; the
    /// shade ahead of it 0.8–1.2. Over the harness's 45 runs every figure is the same from 0.2
    /// to 0.6 but the widths (mean 33.07 frames at 0.2–0.4, 33.29 at 0.6). A reading that is
    /// itself that dark may be the ink seen; only a lighter sight before the tip is the shade.
    pub seen_tip_ratio: f32,
    /// A cell whose step fit dates its arrival at the start of a spell that shows no ink
    /// (hidden, or lighter than [`Self::seen_share`] of it: a sleeve's or a hand's shade over
    /// it) arrives when the brush's tip ([`Self::seen_tip_ratio`]) passes over it, if that is
    /// within this long (seconds; 0, the default: off, the step fit's date stands). On the
    /// stage harness with `--arm` the sleeve's shade lay over a stem's cells 9–18 frames
    /// before the tip (splatter+arm-2, signed+arm-3): their early dates made a burst of their
    /// own, and the stem two elements. At 0.8 s, over `sumie stages --arm`, splatter+arm-2's
    /// worst stroke goes 0.753 → 0.987 whole and signed+arm-3's 0.803 → 0.977 (both precision
    /// 1.0), flower+arm-1's 0.943 → 0.974; arrivals within 10 frames before to 15 after their
    /// truth rise from 0.867 to 0.894 of the ink cells (ordinary runs) and from 0.847 to 0.875
    /// (`--arm`). It stays off because it costs runs that hold their bars today:
    /// rice-paper-3's worst stroke 0.965 → 0.944 (an older leaf's cell, now in its own
    /// leaf's burst, no longer ties the later leaf's pieces across the crossing), a loaded
    /// brush's petals joined across the gap a passing tip that laid no ink fills (`--loaded` recall mean 0.537 → 0.514; orchid+loaded-3 0.7 → 0.6,
    /// flower+loaded-3 0.4 → 0.2, under their floors), and end to end signed-3's precision
    /// 1.0 → 0.909 (a leaf's rim, left at its early date, is an element of its own). At 0.4
    /// s and 0.6 s the same stage runs are lost (at 1.0 s rice-paper-3 too); signed+arm-3
    /// needs more than 0.6 s. Per cell, over the 45 ordinary and 45 `--arm` runs, a tip
    /// 0.1–0.8 s after the spell's start moves 6 and 22 cells closer to their truth for each
    /// it moves away; with `--arm`, from 0.9 s most are a later pass of the brush.
    pub tip_arrival_s: f64,
    /// …and keeps that arrival when, until the step fit's later (trusted) one, it stayed on
    /// average this share darker than its bare paper (0–1) and did not darken at that later
    /// one: drying ink lightens (by up to a third) but stays ink. Measured on the stage
    /// harness's wet-3: the cells this moves read 0.022–0.082 darker (their dark test is
    /// 0.03–0.086), so 0.02 keeps them all; end to end it takes wet-3 from 12 elements to 11
    /// (precision 0.833 → 0.909).
    pub keep_dark: f32,
    /// A leaf painted largely over an older one arrives, over the older ink, only as that ink
    /// darkening again when it passes (by [`Self::darken_ratio`] and [`Self::redarken_levels`],
    /// a cell's settled ink against its readings after, in a step fit of its own). A burst of
    /// such second darkenings holding at least this many cells is a stroke's ink over older
    /// ink: the element painted then holds its pieces that come within
    /// [`Self::darken_reach_share`] of its own ink (a change of light at drift-1's end darkened
    /// the rims of every older leaf at once, and the last element took them all: IoU 0.79
    /// end to end, 0.91 without them), or, when none was (the leaf's own ink outside
    /// the older one too little for a stroke), it is an element of its own with that ink
    /// (0: off). Measured on the stage harness (every preset, seeds 1–3): the overlap preset's
    /// later leaves re-darken 134–580 cells (overlap-3's leaf of 134 had no stroke of its own);
    /// the only other burst no element was painting in is drift-1's leaf laid over an older
    /// one (226 cells, a leaf found that was lost before). A leaf crossing another re-darkens
    /// fewer than this, and `add_darkened` gives it that ink as before.
    pub redarken_min_cells: usize,
    /// A stroke is painted with the hand near: one with dark on the bare paper near its ink
    /// in fewer than this share of its frames (0–1; 0: off) was not painted then, and joins
    /// the stroke it touches ([`Arrival::fold_brushless`]). Measured over the stage harness
    /// (every preset at seeds 1–3, arm at 4–8, five presets loaded: 728 strokes): six strokes
    /// had none at all (bump-2's pale tip dated at the end, drift-1's and drift-2's ink dated
    /// by the exposure's change, webcam-1's, arm-1's one-frame tail), every stroke painted
    /// then had at least 0.33 (a one-cell piece; 0.36 for a whole one, webcam-1's).
    pub brush_share: f64,
    /// A stroke whose pieces (4-connected) hold fewer cells than this on average is dust, not
    /// a brush's ink, and joins the strokes it touches as a stroke with no hand near does.
    /// A burst of older ink darkening again that no element was painting in is no leaf laid
    /// over another when it is dust or has no hand near. After bump-2's camera bump the rims of
    /// the ink read dark for a frame: 36 cells in 26 pieces (1.4 a piece) end to end. Over the
    /// stage harness the brushless strokes were 1.0–2.2 cells a piece, and the strokes folded
    /// at 2 (arm-2's and wet-3's: 1.25 and 1.31) were parts of leaves; a signature's strokes
    /// were 2.6 and more.
    pub dust_piece_cells: f64,
    /// A piece of a later burst cut off from its stroke, every cell of it between older ink
    /// and bare paper, is that older ink's rim darkened by a change of light, and goes to it
    /// ([`rims_to_older`]). drift-1's light change darkened the rims of its older leaves into
    /// the last ones: end to end on this machine recall and precision 0.875 → 1.0, IoU
    /// 0.773 → 0.901. The pieces it moves over the stage harness (every preset, seeds 1–3)
    /// are 1–12 cells, four in five of them a single cell.
    pub rims_to_older: bool,
    /// A stroke left with fewer cells than a stroke ([`Self::min_stroke_fraction`]) once more
    /// of it went to older ink as rims than is left is no stroke: its cells join the stroke
    /// they touch most, which keeps its own timing ([`fold_rimmed`]). The arm lifting off a
    /// leaf whose edge bled under it, or light drifting over older edges, makes a burst that is
    /// mostly such rims, and what is left took the older ink it darkened again as an element
    /// of its own. With `sumie stages --arm`, the strokes folded so were left with 0.08–0.42 of
    /// their cells (drift+arm-1 0.790 → 0.973 whole, wet+arm-3 0.833 → 0.909 precision). A
    /// loaded brush's leaf laid mostly over an older one kept 0.57 (signed+loaded-2): folding
    /// it too loses that leaf (recall 0.800 → 0.733).
    pub fold_rimmed: bool,
    /// Older ink side by side with a later element's cells is where the later stroke was
    /// painted over the older one's edge: that cell was dark already, so it hardly darkens
    /// again, yet both strokes cover it. The later element holds it too, as this share of the
    /// cell from its own side at scan resolution (0–0.5; 0: off): a quarter, the share at
    /// which the scan stage counts a cell as ink (`[scan] cell_share`). Measured on the stage
    /// harness (every preset, seeds 1–3), against 0: the worst run's stroke held by one
    /// element 0.802 → 0.894 (mean 0.905 → 0.966), overlaps held by both elements 0.784 →
    /// 0.904 outside `arm` (mean 0.869 → 0.949), mean IoU 0.963 → 0.966. End to end over the
    /// same runs but turned-scan (42), `sumie score`'s `worst_whole` rose on every run, by up to
    /// 0.063 (mean 0.935 → 0.952), and mean IoU moved by −0.011 to +0.011 (mean 0.919 →
    /// 0.917), a sliver of older ink taken where a later leaf lies along an older one. On
    /// orchid, bamboo and flower at seeds 1–3: at 0.5 orchid-1's IoU fell 0.911 → 0.896, at
    /// 0.35 to 0.904 (0.908 at 0.25), and at 0.15 `worst_whole` rose about half as much.
    /// The older element holds the later one's cell beside its own in the same way: where the
    /// later ink lies over the older's edge, that edge is hidden under it (a 永's stroke
    /// ending in the next one's first cells). Measured against the later side alone: overlaps
    /// held by both at worst 0.904 → 0.918 and arm-1's 0.7 → 1.0, the worst stroke 0.894 →
    /// 0.898 (mean 0.966 → 0.970), the harness's mean IoU −0.008 to +0.001 (mean 0.966 →
    /// 0.964); end to end (45 runs) mean IoU −0.003 to +0.002 (mean 0.919 → 0.918) and
    /// `worst_whole` −0.003 to +0.011.
    pub shared_edge: f64,
    /// A cell's arrival interval starts at the last reading that saw its paper bare: with
    /// nothing over it, and within this share of its dark test of its own bare level (0–1; 1:
    /// any reading lighter than the dark test, as before; 0: at least as light as its bare
    /// level). A reading between paper and ink says neither: an over-exposed camera (webcam,
    /// drift: paper at grey 255) shows pale ink at 0.85–0.95 of the paper, lighter than its
    /// dark test, for hundreds of frames after it came, and the interval started there.
    /// Measured on the stage harness's 45 runs, the runs under 0.99 of truth in interval: 24
    /// at 1 (worst 0.923, drift-2), 18 at 0.7, 13 at 0.5, 8 at 0.3 and 4 at 0 (worst 0.946);
    /// the median width over the runs went from 20 to 21 frames (13–60 → 14–62). Only the
    /// interval moves: hidden ink is taken back on any light reading (`lit`), so elements
    /// are unchanged. Taken back on this one instead, the worst stroke held whole fell on
    /// rice-paper-1 from 0.954 to 0.870, whose pale older ink, in sight all along, went
    /// wholly to the older leaf.
    pub bare_share: f32,
    /// …and a reading this bright or brighter (grey levels) is clipped, not paper seen bare: an
    /// over-exposed camera renders bare paper and pale ink alike at 255, a compressed frame at
    /// 250–255 (drift's and webcam's peaks). Over the stage harness's 45 runs, the worst share
    /// of truth in interval is 0.946 with none (256), 0.964 at 254, 0.986 at 250 and 0.986
    /// at 245; the widest run's median width is 62, 112, 141 and 261 frames (webcam-1's
    /// 16, 50, 100 and 261), for unclipped paper at 245–250 goes too.
    pub clipped_grey: u16,
    /// A reading whose paper light is under this share of the cell's usual light says nothing
    /// of a second darkening (0–1; 0: every reading does; see [`Self::redarken_min_cells`]).
    /// A light sleeve wider than the light estimate's window pulls the estimate down to
    /// itself, to 0.9–0.95 of the usual light (over [`Self::shade_ratio`]), and reads lighter
    /// than the ink it lies on. When it lifted, that ink darkened again, as older ink does
    /// under a leaf painted over it, and the darkening, with the ink the arm hid, became an
    /// element of its own. Measured over the stage harness's 45 runs, the same 45 with `--arm`
    /// and 15 loaded ones: from 0.91 to 0.96 the `--arm` runs' precision rises from a mean of
    /// 0.924 to 0.949–0.950, and the runs with a stroke under 0.95 whole fall from 21 to
    /// 15–16; the ordinary runs' mean IoU moves by 0.004 at most (flower-3: −0.016 at 0.91);
    /// loaded recall's mean goes 0.460 → 0.453 (at 0.93–0.95). At 0.97 orchid-1's worst
    /// stroke falls to 0.940 whole.
    pub log_shade_ratio: f32,
    /// A reading in faint light ([`Self::log_shade_ratio`]) lighter than this share of the
    /// cell's ink darkening says nothing of its level in a quiet window (0: every reading
    /// does; see [`Arrival::add_darkened`]): a light sleeve over the ink, or the arm itself
    /// reading as its own paper, not the ink. The arm lying over older leaves through one
    /// element's quiet window made that ink look bare paper there, and darkened in the next
    /// window, so the next element took the older leaf's ink (skewed-scan+arm-2: 850 cells of
    /// two older leaves, 78 now). A hand's shade over finished work keeps the ink's share of the
    /// light, so it still counts. Measured over the stage harness's 45 runs, the same 45 with
    /// `--arm` and the arm preset at seeds 4–8: from 0.25 to 0.75 the figures are the same;
    /// against 0, the `--arm` runs' mean IoU rises from a mean of 0.948 to 0.952
    /// (skewed-scan+arm-2 0.893 → 0.946, orchid+arm-1 0.910 → 0.948) and arm-8's from 0.725
    /// to 0.915, while the ordinary runs do not move. At 1 the hovering hand's shade over the
    /// flower's washes is left out too: 4 ordinary runs fall under 0.95 whole (0.920).
    pub quiet_faint_share: f32,
    /// A light reading whose paper light is under this share of the cell's usual light does
    /// not say its paper was seen bare, nor its ink in sight (0–1; 0: every light reading
    /// does): a light sleeve over fresh ink pulls the light estimate down to 0.9–0.93 of the
    /// usual light and reads as paper there, ratio 1.0 (bump+arm-2, frames 107–123 after the
    /// ink came at 96). The interval then started after the ink came, and the ink the sleeve
    /// hid, seen when it lifted, was not taken back to its stroke: bump+arm-2's first leaf came
    /// out as two elements (814 + 466 cells). Measured over the stage harness's 45 runs and
    /// the same 45 with `--arm`: from 0.92 to 0.94 the `--arm` runs' precision rises from a
    /// mean of 0.953 to 0.963–0.966 (under 0.9: 10 → 7–8), the runs under 0.95 whole fall
    /// from 12 to 9 and the worst truth in interval rises from 0.895 to 0.924–0.979, while
    /// the ordinary runs' mean IoU moved by 0.0005 at most; at 0.96 drift-3's two-stroke leaf
    /// came apart (precision 0.889). At 0.93: the arm preset at seeds 4–8 was unchanged but
    /// for truth in interval (0.982 → 0.986 at worst), and 45 loaded runs' mean precision went
    /// 0.770 → 0.780. Raised to 0.95 (2026-12-24): over overlap+arm-3's leaf a sleeve read
    /// 0.930–0.932 of the usual light for 8 frames, just above 0.93, and started 324 cells'
    /// intervals 20 frames after their ink came. Over `--arm`'s 45 runs, 0.94, 0.95, 0.96 and
    /// 0.97 leave 5, 3, 2 and 1 runs under 0.99 truth in interval (the worst 0.948 → 0.984;
    /// bump+arm-2 0.957 → 0.996 from 0.95). Every other figure of both sets moves by 0.003,
    /// 0.007, 0.008 and 0.021 at most (turned-scan-2's mean IoU falls 0.979 → 0.958 at 0.97),
    /// and the ordinary runs' mean IoU's mean goes 0.9634 → 0.9634, 0.9633, 0.9630 and 0.9624.
    /// End to end, drift+arm-3 goes from precision 0.889 and 0.583 whole to 1.0 and 0.994 at
    /// 0.94–0.96, and the 45 ordinary captures move by 0.005 at most (turned-scan-2's whole
    /// 0.974 → 0.969; mean IoU's mean 0.9170 → 0.9168). 0.95 is the middle of that range.
    pub lit_shade_ratio: f32,
    /// Ink arrives once and stays: a cell whose paper is seen bare this many times with no dark
    /// reading between, after the dark its step fit took for its ink, was not inked then; its
    /// arrival is looked for again from there (readings; 0: off). On the stage harness's
    /// flower+arm-1 the arm lay over the flower's centre, all ink in the scan so no bare paper
    /// showed it, for 48 frames (0.48–0.76 of the paper), then the paper there was seen bare
    /// for 41 (35 readings at its bare level) before the fourth petal inked it at 273: the
    /// longer dark spell won the step fit, which dated 100 cells at 177. Over the 45 runs with
    /// `--arm`, flower+arm-1's truth in interval rises 0.984 → 0.998, its mean IoU 0.963 →
    /// 0.974 and its worst stroke 0.918 → 0.943 whole (flower+arm-2 0.990 → 0.997 in
    /// interval); the runs under 0.99 in interval fall from 3 to 2. The margin: every figure
    /// of the 45 ordinary runs is the same from 10 to 60; with `--arm` 10–30 agree within
    /// 0.005, and from 45 flower+arm-1 is as before. The 45 loaded runs and the arm preset at
    /// seeds 4–8 move by 0.001 at most.
    pub rebare_readings: u32,
}

impl Default for ArrivalParams {
    fn default() -> Self {
        Self {
            dark_fraction: 0.12,
            dark_share: 0.5,
            min_dark: 0.03,
            base_frames: 8,
            shade_ratio: 0.9,
            level_sample_step: 7,
            stroke_gap_s: 0.25,
            min_burst_fraction: 0.0005,
            min_burst_cells: 2,
            front_cells: 20,
            front_s: 0.05,
            min_stroke_fraction: 0.006,
            reliable_margin: 0.2,
            tail_quantile: 0.97,
            tail_slack_gaps: 3.0,
            end_share: 0.15,
            merge: true,
            merge_gap_s: 1.5,
            merge_hand_share: 0.8,
            merge_reach: 3.0,
            merge_end_ratio: 0.6,
            occlusion_cell: 8,
            occluded_px: 2,
            bare_clear_ink: 2,
            bare_clear_edge: 4,
            darken_ratio: 0.7,
            darken_levels: 4.0,
            redarken_levels: 8.0,
            darken_reach_share: 0.125,
            darken_reach_min: 4,
            darken_min_cells: 3,
            crossing_max_run: 24,
            crossing_piece_cells: 3,
            crossing_angle: 40.0,
            keyframe_alternatives: 6,
            lone_min_cells: 6,
            keep_first: false,
            first_run: 3,
            seen_share: 0.5,
            seen_tip_s: 1.0,
            seen_tip_ratio: 0.4,
            tip_arrival_s: 0.0,
            keep_dark: 0.02,
            redarken_min_cells: 40,
            brush_share: 0.2,
            dust_piece_cells: 2.0,
            rims_to_older: true,
            fold_rimmed: true,
            shared_edge: 0.25,
            bare_share: 0.0,
            clipped_grey: 250,
            log_shade_ratio: 0.94,
            quiet_faint_share: 0.5,
            lit_shade_ratio: 0.95,
            rebare_readings: 20,
        }
    }
}

/// The coarse grid over which occlusion is counted: each occlusion cell holds how many dark
/// bare-paper pixels it saw in a frame.
#[derive(Clone, Copy, Debug)]
struct Occlusion {
    width: usize,
    cell: usize,
    cols: usize,
    rows: usize,
    /// More than this many dark pixels in a cell or a neighbour hides the ink there.
    limit: u8,
}

impl Occlusion {
    fn new(grid: Grid, p: &ArrivalParams) -> Self {
        let cell = p.occlusion_cell.max(1);
        Self {
            width: grid.width,
            cell,
            cols: grid.width.div_ceil(cell),
            rows: grid.height.div_ceil(cell),
            limit: p.occluded_px,
        }
    }

    fn len(&self) -> usize {
        self.cols * self.rows
    }

    /// The occlusion cell holding grid index `i`.
    fn of(&self, i: usize) -> usize {
        (i / self.width / self.cell) * self.cols + (i % self.width) / self.cell
    }

    /// Occlusion cell `k` and its neighbours.
    fn around(&self, k: usize) -> impl Iterator<Item = usize> + use<> {
        let (cols, rows) = (self.cols, self.rows);
        let (cx, cy) = (k % cols, k / cols);
        (cy.saturating_sub(1)..=(cy + 1).min(rows - 1)).flat_map(move |yy| {
            (cx.saturating_sub(1)..=(cx + 1).min(cols - 1)).map(move |xx| yy * cols + xx)
        })
    }

    /// Per occlusion cell, whether it is hidden in a frame whose counts are `occ`: it or a
    /// neighbour holds more than [`Occlusion::limit`] dark bare pixels.
    fn hidden(&self, occ: &[u8]) -> Vec<bool> {
        (0..occ.len())
            .map(|k| self.around(k).any(|n| occ[n] > self.limit))
            .collect()
    }
}

/// Running state over the video.
pub struct Arrival {
    grid: Grid,
    params: ArrivalParams,
    /// Indices of the scan's ink cells, sure and doubtful.
    cells: Vec<u32>,
    /// Per ink cell: whether the scan is only doubtful (the video decides), and how much of
    /// its own bare level it must lose to count as dark.
    doubtful: Vec<bool>,
    drop: Vec<f32>,
    /// Per ink cell: its own bare level (brightness / paper light), from its first readings.
    base: Vec<f32>,
    base_n: Vec<u8>,
    /// Per ink cell: its paper light relative to the frame's, from its first readings.
    light: Vec<f32>,
    light_n: Vec<u8>,
    /// Per ink cell: running sum of (dark ? +1 : -1), its minimum, and where that minimum was.
    sum: Vec<i32>,
    best: Vec<i32>,
    /// Readings counted so far, and when the minimum was reached.
    counted: Vec<u32>,
    counted_at_best: Vec<u32>,
    at: Vec<u32>,
    /// Per ink cell: the last frame its paper was seen bare — as light as its own bare level,
    /// with nothing over it ([`ArrivalParams::bare_share`]) — and that frame as it stood when
    /// `at` was set: the arrival's interval is `since..=at`, the frames between hidden (the
    /// arm, the sleeve or a shadow lay over the ink as it was painted) or read between paper
    /// and ink.
    clear: Vec<u32>,
    /// Per ink cell, its readings of bare paper since its last dark reading.
    bare_run: Vec<u32>,
    since: Vec<u32>,
    /// The same for the last frame it was read light at all with nothing over it: ink that
    /// was in sight, however pale, was not hidden ([`Arrival::take_back_hidden`]).
    lit: Vec<u32>,
    since_lit: Vec<u32>,
    /// Per ink cell: the first frame after `at` it was read dark (0: not yet). The interval
    /// ends later when that reading was too light to be the ink ([`Arrival::see_dark`]).
    seen: Vec<u32>,
    /// Per ink cell: the first dark run ([`ArrivalParams::first_run`]) as
    /// `(at, since, since_lit, seen)` of the step fit had it ended there (0: none yet), the dark
    /// readings in a row, the last frame read light, and the darkening summed over the readings
    /// since that run (running, and as it stood when `at` was last set).
    first: Vec<(u32, u32, u32, u32)>,
    run: Vec<u8>,
    last_light: Vec<u32>,
    first_dark: Vec<(f32, u32)>,
    first_dark_at_best: Vec<(f32, u32)>,
    /// Non-ink cells, for occlusion counting.
    bare: Vec<u32>,
    occlusion: Occlusion,
    frames: u32,
    /// Every frame's readings, on disk so memory stays flat however long the video.
    log: Log,
    /// Whether any stroke had a hand near it ([`Arrival::fold_brushless`]): a capture with
    /// none shows no hands, and their absence says nothing.
    hands_seen: bool,
    /// The frames pushed are every this many of the video's ([`Arrival::every`]): the
    /// method counts in pushed frames and gives its outcome in the video's.
    stride: u64,
}

impl Arrival {
    /// `ink`: the scan's ink on the grid; `sheet`: cells on the paper.
    #[must_use]
    pub fn new(grid: Grid, ink: &InkCells, sheet: &GridMask, params: ArrivalParams) -> Self {
        let any = ink.any();
        let cells: Vec<u32> = (0..grid.len())
            .filter(|&i| any.is_set(i) && sheet.is_set(i))
            .map(|i| i as u32)
            .collect();
        let doubtful = cells
            .iter()
            .map(|&i| ink.doubtful.is_set(i as usize))
            .collect();
        let drop = cells
            .iter()
            .map(|&i| {
                (ink.darkening[i as usize] * params.dark_share)
                    .clamp(params.min_dark, params.dark_fraction.max(params.min_dark))
            })
            .collect();
        let ink = &any;
        let off_sheet = GridMask::from_fn(grid.width, grid.height, |x, y| {
            sheet.data[y * grid.width + x] == 0
        });
        let bare = (0..grid.len())
            .filter(|&i| {
                sheet.data[i] != 0
                    && !ink.near(i, params.bare_clear_ink)
                    && !off_sheet.near(i, params.bare_clear_edge)
            })
            .map(|i| i as u32)
            .collect();
        let n = cells.len();
        let occlusion = Occlusion::new(grid, &params);
        Self {
            grid,
            params,
            cells,
            doubtful,
            drop,
            base: vec![0.0; n],
            base_n: vec![0; n],
            light: vec![0.0; n],
            light_n: vec![0; n],
            log: Log::new(n, occlusion.len()),
            sum: vec![0; n],
            best: vec![0; n],
            counted: vec![0; n],
            counted_at_best: vec![0; n],
            at: vec![0; n],
            clear: vec![0; n],
            bare_run: vec![0; n],
            since: vec![0; n],
            lit: vec![0; n],
            since_lit: vec![0; n],
            seen: vec![0; n],
            first: vec![(0, 0, 0, 0); n],
            run: vec![0; n],
            last_light: vec![0; n],
            first_dark: vec![(0.0, 0); n],
            first_dark_at_best: vec![(0.0, 0); n],
            bare,
            occlusion,
            frames: 0,
            hands_seen: false,
            stride: 1,
        }
    }

    /// The method fed only every `stride`-th frame of the video (frames 0, stride, …): it
    /// counts in the frames it is given, at the rate they come, and its outcome is numbered
    /// in the video's frames.
    #[must_use]
    pub fn every(self, stride: u64) -> Self {
        Self {
            stride: stride.max(1),
            ..self
        }
    }

    /// Number of ink cells tracked.
    #[must_use]
    pub fn ink_cells(&self) -> usize {
        self.cells.len()
    }

    /// Per ink cell, the occlusion cell it lies in.
    fn occlusion_cells(&self) -> Vec<usize> {
        self.cells
            .iter()
            .map(|&i| self.occlusion.of(i as usize))
            .collect()
    }

    /// One frame rectified to the grid (`grey`) and its local paper brightness (`paper`),
    /// both row-major grid-sized; 0 in `grey` means "not seen in this frame". A dark ink cell
    /// near something dark on bare paper (a hand, a sleeve, a shadow) is not counted: it may be
    /// the occluder. So a cell painted under the brush arrives right after its last light frame.
    pub fn push_cells(&mut self, grey: &[u8], paper: &[u8]) {
        let k = 1.0 - self.params.dark_fraction;
        let dark = |i: usize| f32::from(grey[i]) < f32::from(paper[i]) * k;
        let t = self.frames + 1;
        let occlusion = self.occlusion;
        let mut occ = vec![0u8; occlusion.len()];
        for &i in &self.bare {
            let i = i as usize;
            if grey[i] != 0 && dark(i) {
                let o = &mut occ[occlusion.of(i)];
                *o = o.saturating_add(1);
            }
        }
        // Occluded: an occlusion cell (or a neighbour) holds more than a few dark bare pixels.
        let blocked = occlusion.hidden(&occ);
        // The frame's paper level, so a cell's own light can be compared with it: a hand or its
        // shadow over a cell lowers the local light estimate there, not the whole frame's.
        let level = {
            let mut v: Vec<u8> = self
                .bare
                .iter()
                .step_by(self.params.level_sample_step.max(1))
                .map(|&i| paper[i as usize])
                .filter(|p| *p != 0)
                .collect();
            let mid = v.len() / 2;
            if v.is_empty() {
                0.0
            } else {
                f32::from(*v.select_nth_unstable(mid).1)
            }
        };
        // A bit per ink cell, set where its light was faint.
        let mut faint = vec![0u8; self.log.faint_len()];
        for j in 0..self.cells.len() {
            let i = self.cells[j] as usize;
            if grey[i] == 0 || paper[i] == 0 {
                continue;
            }
            let ratio = f32::from(grey[i]) / f32::from(paper[i]);
            // With no bare paper to compare with, every cell is in the frame's light.
            let light = if level > 0.0 {
                f32::from(paper[i]) / level
            } else {
                1.0
            };
            // Whether the light is under this share of the cell's usual light.
            let under = |share: f32| self.light_n[j] > 0 && light < self.light[j] * share;
            // Faint light, brighter than deep shade, may be a light sleeve's over the cell…
            if under(self.params.log_shade_ratio) {
                faint[j / 8] |= 1 << (j % 8);
            }
            // …and a light reading there may be that sleeve over the ink, not its paper.
            let sleeve = under(self.params.lit_shade_ratio);
            // In deep shade (the hand, the arm or their shadow over the cell) a reading says
            // nothing, light or dark: the light estimate there is the occluder's.
            if under(self.params.shade_ratio) {
                continue;
            }
            if self.light_n[j] < self.params.base_frames {
                let n = f32::from(self.light_n[j]);
                self.light[j] = (self.light[j] * n + light) / (n + 1.0);
                self.light_n[j] += 1;
            }
            let hidden = blocked[occlusion.of(i)];
            // The cell's own bare level: its first light readings with nothing over it.
            if !hidden && self.base_n[j] < self.params.base_frames && !dark(i) {
                let n = f32::from(self.base_n[j]);
                self.base[j] = (self.base[j] * n + ratio) / (n + 1.0);
                self.base_n[j] += 1;
            }
            let d = if self.base_n[j] > 0 {
                ratio < self.base[j] * (1.0 - self.drop[j])
            } else {
                dark(i)
            };
            // Dark next to an occluder may be the occluder; light is light whatever is near.
            if d && hidden {
                continue;
            }
            if !d && !hidden && !sleeve {
                self.lit[j] = t;
                // Paper seen bare: as light as the cell's own bare level, and not clipped.
                let bare = self.base_n[j] == 0
                    || ratio >= self.base[j] * (1.0 - self.drop[j] * self.params.bare_share);
                if bare && u16::from(grey[i]) < self.params.clipped_grey {
                    self.clear[j] = t;
                    self.bare_run[j] += 1;
                }
            }
            if d {
                self.bare_run[j] = 0;
            } else if self.bare_run[j] == self.params.rebare_readings
                && self.params.rebare_readings > 0
                && self.sum[j] > self.best[j]
            {
                // Ink arrives once and stays: paper seen bare this long after the dark the
                // step fit took for it was something over the cell, not its ink.
                self.best[j] = self.sum[j];
                self.first[j] = (0, 0, 0, 0);
                self.run[j] = 0;
                self.first_dark[j] = (0.0, 0);
            }
            self.first_run(j, d, ratio, t);
            self.sum[j] += if d { 1 } else { -1 };
            self.counted[j] += 1;
            if self.sum[j] < self.best[j] {
                self.best[j] = self.sum[j];
                self.at[j] = t;
                // Light under a hand may be the hand's shadow over wet ink: the interval reaches
                // back to the last reading that saw the cell's paper bare.
                self.since[j] = self.clear[j];
                self.since_lit[j] = self.lit[j];
                self.seen[j] = 0;
                self.counted_at_best[j] = self.counted[j];
                self.first_dark_at_best[j] = self.first_dark[j];
            } else if d && self.seen[j] == 0 {
                self.seen[j] = t;
            }
        }
        let rec: Vec<u8> = self
            .cells
            .iter()
            .map(|&i| {
                let i = i as usize;
                if grey[i] == 0 || paper[i] == 0 {
                    0
                } else {
                    (u32::from(grey[i]) * 255 / u32::from(paper[i])).clamp(1, 255) as u8
                }
            })
            .collect();
        self.log.append(&rec, &occ, &faint);
        self.frames += 1;
    }

    /// One counted reading of ink cell `j` (`dark` or not, `ratio` of the paper's light) in
    /// frame `t`: the first dark run, and the darkening since it.
    fn first_run(&mut self, j: usize, dark: bool, ratio: f32, t: u32) {
        if self.first[j].0 != 0 {
            let base = self.base[j].max(1e-3);
            let fd = &mut self.first_dark[j];
            fd.0 += 1.0 - ratio / base;
            fd.1 += 1;
            return;
        }
        if !dark {
            self.run[j] = 0;
            self.last_light[j] = t;
            return;
        }
        self.run[j] += 1;
        if self.run[j] == 1 {
            // Where the interval would be, had the step fit ended at this run.
            self.first[j] = (0, self.clear[j], self.lit[j], t);
        }
        if self.run[j] >= self.params.first_run.max(1) {
            self.first[j].0 = self.last_light[j].max(1);
        }
    }

    /// Ink arrives once: a cell whose step fit dates its arrival after its first dark run,
    /// while it stayed darker than its paper between ([`ArrivalParams::keep_dark`]), only
    /// dried lighter after it (or spread there): its arrival is that first run.
    fn keep_first_arrivals(&mut self) {
        if !self.params.keep_first {
            return;
        }
        for j in 0..self.cells.len() {
            let (at, since, since_lit, seen) = self.first[j];
            let (sum, n) = self.first_dark_at_best[j];
            // Only a step fit that is trusted dates ink late; an untrusted one is filled from
            // its neighbours.
            let after_n = f64::from(self.counted[j] - self.counted_at_best[j]).max(1.0);
            let trusted =
                f64::from(self.sum[j] - self.best[j]) / after_n > self.params.reliable_margin;
            if at == 0 || at >= self.at[j] || n == 0 || !trusted {
                continue;
            }
            let before = sum / n as f32;
            let (all, all_n) = self.first_dark[j];
            let after = if all_n > n {
                (all - sum) / (all_n - n) as f32
            } else {
                before
            };
            // It did not darken where the step fit dates it (by half its dark test): that
            // step is drying or noise about the threshold, not ink landing.
            if before >= self.params.keep_dark && after - before < self.drop[j] * 0.5 {
                self.at[j] = at;
                self.since[j] = since;
                self.since_lit[j] = since_lit;
                self.seen[j] = seen;
                // Reliable: it has been ink from then on.
                self.sum[j] = self.best[j] + self.counted[j] as i32;
                self.counted_at_best[j] = 0;
            }
        }
    }

    /// Ends the stream: strokes, grouped into elements, with keyframes.
    #[must_use]
    pub fn finish_stream(mut self, clock: &Clock) -> Outcome {
        // The frames pushed, timed: the video's clock at every stride-th frame.
        let clock = &clock.every(self.stride);
        self.keep_first_arrivals();
        self.log.seal();
        let n = self.cells.len();
        let frames = self.frames as usize;
        // A cell that never settles dark (margin ≤ 0) has no trustworthy arrival.
        let reliable: Vec<bool> = (0..n)
            .map(|j| {
                // Mostly dark in the readings counted since arrival (skipped ones say nothing).
                let after = f64::from(self.counted[j] - self.counted_at_best[j]).max(1.0);
                f64::from(self.sum[j] - self.best[j]) / after > self.params.reliable_margin
            })
            .collect();
        self.tip_arrivals(&reliable, clock.frames(self.params.tip_arrival_s));
        // Ink is what the scan is sure of, and what it doubted but the video saw arrive.
        let is_ink = {
            let mut v = vec![false; self.grid.len()];
            for (j, &i) in self.cells.iter().enumerate() {
                v[i as usize] = !self.doubtful[j] || reliable[j];
            }
            v
        };
        let mut hist = vec![0usize; frames + 1];
        for j in (0..n).filter(|&j| reliable[j]) {
            hist[self.at[j] as usize] += 1;
        }
        let total = reliable.iter().filter(|r| **r).count().max(1);
        let min_count = ((total as f64 * self.params.min_burst_fraction) as usize)
            .max(self.params.min_burst_cells);
        let gap = (self.params.stroke_gap_s * clock.fps).round().max(1.0) as usize;
        let bursts = bursts(
            &hist,
            min_count,
            (gap, |a, b| clock.span(a as u64, b as u64)),
            (total as f64 * self.params.min_stroke_fraction) as usize,
        );

        let bursts = {
            let at = self.arrivals_on_grid(&reliable);
            let within = (self.params.front_s * clock.fps).round() as u32;
            let fronts = fronts(&at, self.grid, within, self.params.front_cells);
            let quiet = Quiet {
                gap,
                min_cells: (total as f64 * self.params.min_stroke_fraction) as usize,
                reach: self.params.crossing_max_run,
            };
            quiet.split(bursts, &fronts, &at, &is_ink, self.grid, |a, b| {
                clock.span(a as u64, b as u64)
            })
        };
        // Label each cell with its burst; cells outside any burst take a neighbour's later.
        let mut label = vec![u32::MAX; self.grid.len()];
        for (j, &i) in self.cells.iter().enumerate() {
            let t = self.at[j] as usize;
            if let Some(b) = bursts
                .iter()
                .position(|&(s, e)| (s..=e).contains(&t))
                .filter(|_| reliable[j])
            {
                label[i as usize] = b as u32;
            }
        }
        self.take_back_hidden(&mut label, &bursts, &reliable);
        fill_labels(&mut label, &is_ink, self.grid.width, self.grid.height);
        let min_cells = (total as f64 * self.params.min_stroke_fraction) as usize;
        dissolve_small(&mut label, bursts.len(), min_cells, &is_ink, self.grid);
        let mut bursts = bursts;
        self.lone_pieces(&mut label, &mut bursts, &is_ink, &reliable);
        let rims = if self.params.rims_to_older {
            let starts: Vec<usize> = bursts.iter().map(|b| b.0).collect();
            rims_to_older(&label, &starts, &is_ink, self.grid)
        } else {
            Vec::new()
        };

        let slack = (gap as f64 * self.params.tail_slack_gaps).round() as u64;
        let mut strokes: Vec<Stroke> = bursts
            .iter()
            .enumerate()
            .map(|(b, &(s, e))| {
                let cells = Cells {
                    label: &label,
                    ink: &self.cells,
                    at: &self.at,
                };
                Stroke::from_label(
                    &cells,
                    b as u32,
                    self.grid,
                    (s as u64, e as u64),
                    (slack, clock),
                    &self.params,
                )
            })
            .collect();
        // A rim moves to the older ink's stroke, which keeps its own timing.
        let mut rimmed = vec![0; strokes.len()];
        for (piece, from, to) in rims {
            rimmed[from as usize] += piece.len();
            for i in piece {
                strokes[from as usize].mask.data[i] = 0;
                strokes[to as usize].mask.data[i] = 255;
            }
        }
        if self.params.fold_rimmed {
            fold_rimmed(&mut strokes, &rimmed, min_cells);
        }
        strokes.retain(|s| s.mask.count() > 0);
        let seen_ink = self.see_dark(&reliable, clock.frames(self.params.seen_tip_s));
        self.fold_brushless(&mut strokes);
        // Lone pieces were added after the bursts: every stroke in the order it was painted.
        strokes.sort_by_key(|s| (s.first, s.last));
        let hand_stayed: Vec<f64> = strokes
            .windows(2)
            .map(|w| self.hand_near(w[0].end, w[0].last + 1, w[1].first))
            .collect();
        let elements = group(&strokes, &hand_stayed, &self.params, clock);
        let mut grouped: Vec<(GridElement, u64)> = elements
            .into_iter()
            .map(|g| g.into_element(self.grid))
            .collect();
        let painted_over =
            self.add_redarkened(&mut grouped, &reliable, (min_count, gap, slack), clock);
        let mut out = Outcome {
            elements: Vec::new(),
            candidates: Vec::new(),
            arrival: Vec::new(),
            intervals: vec![None; self.grid.len()],
            strokes: strokes
                .iter()
                .map(|s| GridStroke {
                    mask: s.mask.clone(),
                    first_frame: s.first,
                    last_frame: s.last,
                })
                .chain(painted_over)
                .collect(),
        };
        let next_first: Vec<u64> = grouped
            .iter()
            .skip(1)
            .map(|(e, _)| e.first_frame)
            .chain(std::iter::once(frames as u64))
            .collect();
        // Each element's quiet window: complete, and the next not yet begun.
        let mut windows = Vec::with_capacity(grouped.len());
        for ((mut e, complete), next) in grouped.into_iter().zip(next_first) {
            // Strictly after the tip's last cell when there is room before the next element.
            let done = if complete < next {
                complete
            } else {
                e.last_frame
            };
            let window = self.occlusion_near(&e.mask, done, next);
            windows.push((done, next.max(done + 1) - 1));
            let (kf, cands) = pick_keyframe(
                &window,
                next,
                done,
                self.params.keyframe_alternatives,
                self.stride,
            );
            e.keyframe = kf;
            out.candidates.extend(cands);
            out.elements.push(e);
        }
        fill_crossing_pieces(&mut out.elements, &self.params);
        fill_crossings(&mut out.elements, self.params.crossing_max_run);
        self.add_darkened(&mut out.elements, &windows);
        for e in &mut out.elements {
            let last = e.parts.len().saturating_sub(1);
            if let Some(p) = e.parts.get_mut(last) {
                // The last stroke completes the element: its keyframe is the element's.
                p.keyframe = e.keyframe;
            }
            e.settle_parts();
        }
        share_edges(&mut out.elements, self.params.shared_edge);
        let mut seen = vec![None; self.grid.len()];
        for (j, &i) in self.cells.iter().enumerate().filter(|(j, _)| reliable[*j]) {
            seen[i as usize] = Some(u64::from(self.at[j]));
            let seen = if seen_ink[j] == 0 {
                self.at[j]
            } else {
                seen_ink[j]
            };
            out.intervals[i as usize] = Some((u64::from(self.since[j]), u64::from(seen)));
        }
        out.arrival = super::grid::arrival_frames(&out.elements, self.grid.len(), |i| seen[i]);
        out.in_video_frames(self.stride)
    }
}

impl Arrival {
    /// Per grid cell, the arrival of its ink where that is `reliable` (`None` elsewhere).
    fn arrivals_on_grid(&self, reliable: &[bool]) -> Vec<Option<u32>> {
        let mut at = vec![None; self.grid.len()];
        for (j, &i) in self.cells.iter().enumerate().filter(|(j, _)| reliable[*j]) {
            at[i as usize] = Some(self.at[j]);
        }
        at
    }

    /// Pieces of ink (4-connected) that no burst's label reached, of at least
    /// [`ArrivalParams::lone_min_cells`] cells with a reliable arrival: each becomes a burst
    /// of its own, from its cells' earliest reliable arrival to their tail quantile.
    fn lone_pieces(
        &self,
        label: &mut [u32],
        bursts: &mut Vec<(usize, usize)>,
        is_ink: &[bool],
        reliable: &[bool],
    ) {
        let (w, h) = (self.grid.width, self.grid.height);
        let at = self.arrivals_on_grid(reliable);
        let mut seen = vec![false; w * h];
        for start in 0..w * h {
            if seen[start] || !is_ink[start] || label[start] != u32::MAX {
                continue;
            }
            seen[start] = true;
            let mut piece = vec![start];
            let mut k = 0;
            while k < piece.len() {
                for j in side_neighbours(piece[k], w, h) {
                    if !seen[j] && is_ink[j] && label[j] == u32::MAX {
                        seen[j] = true;
                        piece.push(j);
                    }
                }
                k += 1;
            }
            let times: Vec<usize> = piece
                .iter()
                .filter_map(|&i| at[i].map(|t| t as usize))
                .collect();
            if times.len() < self.params.lone_min_cells.max(1) {
                continue;
            }
            // Its end is the tail quantile of its arrivals, as a burst's is: a cell or two
            // dated late under the hand does not stretch it.
            let mut times = times;
            times.sort_unstable();
            let first = times[0];
            let last = times[((times.len() - 1) as f64 * self.params.tail_quantile) as usize];
            let b = bursts.len() as u32;
            bursts.push((first, last));
            for &i in &piece {
                label[i] = b;
            }
        }
    }

    /// Ink hidden as it was painted (under the arm, the sleeve, a shadow) is first seen late,
    /// in a later burst. A cell whose interval began before its own burst and reaches back
    /// into an earlier burst's frames, touching that burst's cells, is that burst's: grown
    /// out from each burst, so a stroke keeps the ink it laid down under the arm.
    fn take_back_hidden(&self, label: &mut [u32], bursts: &[(usize, usize)], reliable: &[bool]) {
        let (w, h) = (self.grid.width, self.grid.height);
        let mut of = vec![u32::MAX; w * h];
        for (j, &i) in self.cells.iter().enumerate() {
            if reliable[j] {
                of[i as usize] = j as u32;
            }
        }
        let mut queue: std::collections::VecDeque<usize> =
            (0..label.len()).filter(|&i| label[i] != u32::MAX).collect();
        while let Some(i) = queue.pop_front() {
            let b = label[i];
            let end = bursts[b as usize].1 as u32;
            for n in side_neighbours(i, w, h) {
                let (ln, jn) = (label[n], of[n]);
                if ln == u32::MAX || ln <= b || jn == u32::MAX {
                    continue;
                }
                let since = self.since_lit[jn as usize];
                if since < bursts[ln as usize].0 as u32 && since <= end {
                    label[n] = b;
                    queue.push_back(n);
                }
            }
        }
    }

    /// Ink arrives under the brush, and the brush comes with a hand: a stroke with nothing
    /// dark on the bare paper near it in all but [`ArrivalParams::brush_share`] of its frames
    /// was not painted then. It is ink whose arrival the light misdated (an exposure change
    /// at the end, a pale tip under drifting light): each piece of it joins the stroke it
    /// touches, and ink touching none is left out of the elements.
    fn fold_brushless(&mut self, strokes: &mut Vec<Stroke>) {
        if self.params.brush_share <= 0.0 {
            return;
        }
        let (w, h) = (self.grid.width, self.grid.height);
        let brushless: Vec<bool> = strokes
            .iter()
            .map(|s| self.no_hand_near(&s.mask, s.first, s.last + 1))
            .collect();
        // A capture in which no stroke had a hand near shows no hands at all: nothing to go by.
        self.hands_seen = !brushless.iter().all(|b| *b);
        // Dust is no stroke either, hand or not: a brush lays ink in pieces wider than a cell.
        let brushless: Vec<bool> = strokes
            .iter()
            .zip(brushless)
            .map(|(s, b)| (b && self.hands_seen) || self.is_dust(&s.mask))
            .collect();
        // Its ink goes, piece by piece, to the strokes it touches: each cell to the nearest it
        // connects to through the brushless ink.
        let mut owner = vec![u32::MAX; w * h];
        let mut free = vec![false; w * h];
        for (k, s) in strokes.iter().enumerate() {
            for i in s.mask.cells() {
                if brushless[k] {
                    free[i] = owner[i] == u32::MAX;
                } else {
                    owner[i] = k as u32;
                    free[i] = false;
                }
            }
        }
        let mut queue: std::collections::VecDeque<usize> =
            (0..w * h).filter(|&i| owner[i] != u32::MAX).collect();
        while let Some(i) = queue.pop_front() {
            for n in side_neighbours(i, w, h) {
                if free[n] {
                    free[n] = false;
                    owner[n] = owner[i];
                    strokes[owner[i] as usize].mask.data[n] = 255;
                    queue.push_back(n);
                }
            }
        }
        let mut k = 0;
        strokes.retain(|_| {
            k += 1;
            !brushless[k - 1]
        });
    }

    /// Whether nothing dark lay on the bare paper near `mask` in all but
    /// [`ArrivalParams::brush_share`] of the frames `from..to`: no hand painted it then.
    fn no_hand_near(&mut self, mask: &GridMask, from: u64, to: u64) -> bool {
        let window = self.occlusion_near(mask, from, to);
        let near = window.iter().filter(|(_, c)| *c > 0).count();
        (near as f64) < self.params.brush_share * window.len().max(1) as f64
    }

    /// Whether `mask`'s pieces hold fewer than [`ArrivalParams::dust_piece_cells`] cells on
    /// average: dust, not a brush's ink.
    fn is_dust(&self, mask: &GridMask) -> bool {
        (mask.count() as f64) < self.params.dust_piece_cells * mask.side_components().len() as f64
    }

    /// The share of frames `from..to` in which anything dark lay on the bare paper near `at`
    /// (grid px): the hand, resting or hovering there (1 when there are no such frames).
    fn hand_near(&mut self, at: (f64, f64), from: u64, to: u64) -> f64 {
        let (w, h) = (self.grid.width, self.grid.height);
        let i = (at.1.round().max(0.0) as usize).min(h - 1) * w
            + (at.0.round().max(0.0) as usize).min(w - 1);
        let k = self.occlusion.of(i);
        let (mut frames, mut near) = (0u32, 0u32);
        for f in from..to {
            let Some((_, occ)) = self.log.read(f) else {
                break;
            };
            frames += 1;
            near += u32::from(self.occlusion.around(k).any(|q| occ[q] > 0));
        }
        if frames == 0 {
            1.0
        } else {
            f64::from(near) / f64::from(frames)
        }
    }

    /// Per ink cell, the median of its unoccluded readings over `frames` (0: never seen),
    /// leaving out those in faint light lighter than [`ArrivalParams::quiet_faint_share`] of
    /// the cell's ink darkening.
    fn quiet_level(&mut self, frames: (u64, u64)) -> Vec<u8> {
        let n = self.cells.len();
        let of = self.occlusion_cells();
        // Per cell, the lightest reading (0–255 of the paper's light) faint light may give.
        let share = self.params.quiet_faint_share;
        let lightest: Vec<f32> = (0..n)
            .map(|j| {
                let (sum, k) = self.first_dark[j];
                let ink = if k > 0 { sum / k as f32 } else { 0.0 };
                255.0 * self.base[j] * (1.0 - share * ink)
            })
            .collect();
        let mut readings: Vec<Vec<u8>> = vec![Vec::new(); n];
        for f in frames.0..=frames.1.min(u64::from(self.frames.saturating_sub(1))) {
            let Some((cells, occ, faint)) = self.log.read_all(f) else {
                break;
            };
            let hidden = self.occlusion.hidden(&occ);
            for j in 0..n {
                let faint = faint[j / 8] & (1 << (j % 8)) != 0;
                if faint && share > 0.0 && f32::from(cells[j]) > lightest[j] {
                    continue;
                }
                if cells[j] != 0 && !hidden[of[j]] {
                    readings[j].push(cells[j]);
                }
            }
        }
        readings
            .into_iter()
            .map(|mut r| {
                if r.is_empty() {
                    return 0;
                }
                let mid = r.len() / 2;
                *r.select_nth_unstable(mid).1
            })
            .collect()
    }

    /// For each frame in `from..to`, how many dark bare-paper pixels lie near `mask`.
    fn occlusion_near(&mut self, mask: &GridMask, from: u64, to: u64) -> Window {
        let occlusion = self.occlusion;
        let near: std::collections::BTreeSet<usize> = mask
            .cells()
            .flat_map(|i| occlusion.around(occlusion.of(i)))
            .collect();
        (from..to.min(u64::from(self.frames)))
            .map_while(|f| {
                let (_, occ) = self.log.read(f)?;
                Some((f, near.iter().map(|k| u32::from(occ[*k])).sum()))
            })
            .collect()
    }

    /// Older ink that an element painted over: darker in the element's quiet window than in
    /// the previous element's (or, where that window did not see it, the last that did: only
    /// this element was painted in between), next to the
    /// element's own ink. This is the paper's differencing between keyframes, done on the
    /// median unoccluded brightness inside the scan's ink, so overlaps along a stroke and joins
    /// at a base are found, not just crossings.
    fn add_darkened(&mut self, elements: &mut [GridElement], windows: &[(u64, u64)]) {
        let (w, h) = (self.grid.width, self.grid.height);
        let mut older = vec![false; w * h];
        let mut before = Vec::new();
        for k in 0..elements.len() {
            let after = self.quiet_level(windows[k]);
            if k > 0 {
                let mut dark = vec![false; w * h];
                for (j, &i) in self.cells.iter().enumerate() {
                    let i = i as usize;
                    let (b, a) = (f32::from(before[j]), f32::from(after[j]));
                    dark[i] = older[i]
                        && elements[k].mask.data[i] == 0
                        && b > 0.0
                        && a > 0.0
                        && a < self.params.darken_ratio * b
                        && b - a >= self.params.darken_levels;
                }
                let reach = ((w as f64 * self.params.darken_reach_share) as usize)
                    .max(self.params.darken_reach_min);
                for i in grow_into(
                    &dark,
                    &elements[k].mask,
                    reach,
                    self.params.darken_min_cells,
                ) {
                    elements[k].mask.data[i] = 255;
                }
            }
            for (o, v) in older.iter_mut().zip(&elements[k].mask.data) {
                *o |= *v != 0;
            }
            // A cell unseen in this window keeps its level from the last window that saw it.
            if k > 0 {
                for (b, a) in before.iter_mut().zip(after) {
                    if a > 0 {
                        *b = a;
                    }
                }
            } else {
                before = after;
            }
        }
    }
}

impl Arrival {
    /// Per ink cell that is `reliable`, has a first dark reading and passes `with`: the
    /// darkening a reading must show to see its ink ([`ArrivalParams::seen_share`] of its
    /// ink's mean darkening since its first dark run), and the darkening from which a reading
    /// is the brush's tip over it ([`ArrivalParams::seen_tip_ratio`]).
    fn sights(&self, reliable: &[bool], with: impl Fn(usize) -> bool) -> Vec<Option<(f32, f32)>> {
        (0..self.cells.len())
            .map(|j| {
                let (sum, k) = self.first_dark[j];
                (reliable[j] && k > 0 && with(j)).then(|| {
                    let ink = sum / k as f32;
                    let tip = if self.params.seen_tip_ratio > 0.0 {
                        1.0 - self.params.seen_tip_ratio * (1.0 - ink)
                    } else {
                        f32::INFINITY
                    };
                    (self.params.seen_share * ink, tip)
                })
            })
            .collect()
    }

    /// Ink arrives under the brush ([`ArrivalParams::tip_arrival_s`]). A cell whose step fit
    /// dates its arrival at the start of a spell of readings that show no ink (hidden by an
    /// occluder near it, or lighter than [`ArrivalParams::seen_share`] of its ink: a shade
    /// ahead of the brush), ended within `tip_frames` by the brush's tip over it
    /// ([`ArrivalParams::seen_tip_ratio`]), arrives at that tip. A tip from where its paper
    /// was last seen bare to the step fit's arrival laid its ink then, and a reading that sees
    /// the ink before any tip keeps the step fit's date. Its interval still starts where its
    /// paper was last seen bare.
    fn tip_arrivals(&mut self, reliable: &[bool], tip_frames: u32) {
        if tip_frames == 0 || self.params.seen_share <= 0.0 {
            return;
        }
        let need = self.sights(reliable, |j| self.at[j] != 0);
        // Open from where each cell's paper was last seen bare.
        let pending = (0..self.cells.len())
            .filter(|&j| need[j].is_some())
            .map(|j| {
                (
                    j,
                    if self.since[j] != 0 {
                        self.since[j]
                    } else {
                        self.at[j]
                    },
                    (),
                )
            })
            .collect();
        let of = self.occlusion_cells();
        let mut moved = Vec::new();
        self.log.sweep(
            &self.occlusion,
            self.frames,
            pending,
            |t, cells, hidden, j, ()| {
                let Some((need, tip)) = need[j] else {
                    return false;
                };
                let darkening = 1.0 - f32::from(cells[j]) / 255.0 / self.base[j].max(1e-3);
                let under_tip = cells[j] != 0 && darkening >= tip;
                if t <= self.at[j] {
                    // A tip before the arrival laid the ink (it may hide the cell's neighbours).
                    return !under_tip;
                }
                if under_tip {
                    moved.push((j, t - 1));
                    return false;
                }
                let sight = cells[j] != 0 && !hidden[of[j]] && darkening >= need;
                !sight && t - self.at[j] < tip_frames
            },
        );
        for (j, f) in moved {
            self.at[j] = self.at[j].max(f);
        }
    }

    /// Per ink cell, where its arrival interval ends: its first reading after its arrival,
    /// with nothing over it, at least [`ArrivalParams::seen_share`] as dark as its ink's mean
    /// darkening since its first dark run (a handle or a shade over the cell before the ink
    /// came is not the ink seen), or its first dark reading when it has no such reading. When
    /// the brush's tip passes over the cell within [`ArrivalParams::seen_tip_s`] after that
    /// reading (a reading under [`ArrivalParams::seen_tip_ratio`] of the ink's mean light), the
    /// reading was a shade ahead of the brush: the ink is seen at the first such reading from
    /// the tip on (the tip itself may be it).
    fn see_dark(&mut self, reliable: &[bool], tip_frames: u32) -> Vec<u32> {
        let mut seen = self.seen.clone();
        let share = self.params.seen_share;
        if share <= 0.0 {
            return seen;
        }
        let n = self.cells.len();
        let need = self.sights(reliable, |j| self.seen[j] != 0);
        // Each cell with the frame a reading seemed to see its ink (0: none yet) and whether
        // that reading was lighter than the tip.
        let pending = (0..n)
            .filter(|&j| need[j].is_some())
            .map(|j| (j, self.at[j], (0, false)))
            .collect();
        let of = self.occlusion_cells();
        let open = self.log.sweep(
            &self.occlusion,
            self.frames,
            pending,
            |t, cells, hidden, j, (sight, pale)| {
                let Some((need, tip)) = need[j] else {
                    return false;
                };
                let r = f32::from(cells[j]) / 255.0;
                let darkening = 1.0 - r / self.base[j].max(1e-3);
                let under_tip = cells[j] != 0 && darkening >= tip;
                if *sight != 0 {
                    if *pale && under_tip {
                        *sight = 0;
                    } else if t - *sight < tip_frames {
                        return true;
                    } else {
                        seen[j] = seen[j].max(*sight);
                        return false;
                    }
                }
                if cells[j] != 0 && !hidden[of[j]] && darkening >= need {
                    if tip_frames == 0 {
                        seen[j] = seen[j].max(t);
                        return false;
                    }
                    (*sight, *pale) = (t, !under_tip);
                }
                true
            },
        );
        for (j, (sight, _)) in open {
            if sight != 0 {
                seen[j] = seen[j].max(sight);
            }
        }
        seen
    }

    /// Per ink cell, when its settled ink darkened again for good (0: it did not): a step fit
    /// like the arrival's over its unoccluded readings in full light
    /// ([`ArrivalParams::log_shade_ratio`]) from `settle` frames after its ink was first
    /// seen, against the mean of its first [`ArrivalParams::base_frames`] of them, a
    /// reading darker by [`ArrivalParams::darken_ratio`] and [`ArrivalParams::redarken_levels`]
    /// counting +1 and any other −1; trusted by [`ArrivalParams::reliable_margin`] as arrivals
    /// are, with at least `base_frames` readings before it and after it.
    fn redarkening(&mut self, reliable: &[bool], settle: u32) -> Vec<u32> {
        let n = self.cells.len();
        let (ratio, levels) = (self.params.darken_ratio, self.params.redarken_levels);
        let base_frames = self.params.base_frames.max(1);
        let from: Vec<u32> = (0..n)
            .map(|j| self.at[j].max(self.seen[j]) + settle)
            .collect();
        let mut level = vec![(0.0f32, 0u8); n];
        // Running sum, its minimum, where it was, and the readings counted then and in all.
        let mut fit = vec![(0i32, 0i32, 0u32, 0u32, 0u32); n];
        let of = self.occlusion_cells();
        for f in 0..self.frames {
            let Some((cells, occ, faint)) = self.log.read_all(u64::from(f)) else {
                break;
            };
            let t = f + 1;
            let hidden = self.occlusion.hidden(&occ);
            for j in 0..n {
                if !reliable[j] || cells[j] == 0 || t < from[j] || hidden[of[j]] {
                    continue;
                }
                // In faint light (a light sleeve over the ink) a reading says nothing of it.
                if faint[j / 8] & (1 << (j % 8)) != 0 {
                    continue;
                }
                let r = f32::from(cells[j]);
                let (l, ln) = &mut level[j];
                if *ln < base_frames {
                    *l = (*l * f32::from(*ln) + r) / f32::from(*ln + 1);
                    *ln += 1;
                    continue;
                }
                let darker = r < *l * ratio && *l - r >= levels;
                let (sum, best, at, at_n, counted) = &mut fit[j];
                *sum += if darker { 1 } else { -1 };
                *counted += 1;
                if *sum < *best {
                    *best = *sum;
                    *at = t;
                    *at_n = *counted;
                }
            }
        }
        fit.iter()
            .map(|&(sum, best, at, at_n, counted)| {
                // Settled first (so ink still darkening as it lands is not painted over), then
                // darker for good.
                let after = counted - at_n;
                let trusted = at_n >= u32::from(base_frames)
                    && after >= u32::from(base_frames)
                    && f64::from(sum - best) / f64::from(after) > self.params.reliable_margin;
                if trusted { at + 1 } else { 0 }
            })
            .collect()
    }

    /// Older ink a stroke painted over, as the video shows it: bursts of second darkenings
    /// ([`Self::redarkening`], [`ArrivalParams::redarken_min_cells`]) go to the element
    /// painted in their frames (within `slack`), or become an element of their own with the
    /// ink that arrived in them (taken from the elements it was filled into). `burst` is the
    /// arrival bursts' `(min_count, gap, slack)`. Returns the new elements' strokes.
    fn add_redarkened(
        &mut self,
        grouped: &mut Vec<(GridElement, u64)>,
        reliable: &[bool],
        (min_count, gap, slack): (usize, usize, u64),
        clock: &Clock,
    ) -> Vec<GridStroke> {
        let min_cells = self.params.redarken_min_cells;
        if min_cells == 0 {
            return Vec::new();
        }
        let again = self.redarkening(reliable, gap as u32);
        let mut hist = vec![0usize; self.frames as usize + 2];
        for &t in again.iter().filter(|t| **t > 0) {
            hist[t as usize] += 1;
        }
        let mut out = Vec::new();
        let span = |a: usize, b: usize| clock.span(a as u64, b as u64);
        for (s, e) in bursts(&hist, min_count, (gap, span), min_cells) {
            let (s, e) = (s as u64, e as u64);
            let mut mask = GridMask::empty(self.grid);
            for (j, &i) in self.cells.iter().enumerate() {
                if (s..=e).contains(&u64::from(again[j])) {
                    mask.set(i as usize);
                }
            }
            let during = |el: &GridElement| {
                let (a, b) = (el.first_frame.saturating_sub(slack), el.last_frame + slack);
                b.min(e).saturating_sub(a.max(s)) + u64::from(a <= e && s <= b)
            };
            let painting = (0..grouped.len())
                .filter(|&k| during(&grouped[k].0) > 0)
                .max_by_key(|&k| during(&grouped[k].0));
            if let Some(k) = painting {
                // Only the older ink near the element's own (as far as a leaf laid along an
                // older one hides itself): a change of light darkens the rims of every older
                // stroke at once, far from the one painted then.
                let reach = ((self.grid.width as f64 * self.params.darken_reach_share) as usize)
                    .max(self.params.darken_reach_min);
                let el = &mut grouped[k].0;
                for i in pieces_near(&mask, &el.mask, reach) {
                    el.mask.set(i);
                }
                continue;
            }
            // No element was painted then. Older ink darkening all over the sheet at once with
            // no hand near (a bump of the camera), or as dust, is no leaf laid over another.
            if (self.hands_seen && self.no_hand_near(&mask, s, e + 1)) || self.is_dust(&mask) {
                continue;
            }
            // Its own ink is what arrived in these frames.
            let (a, b) = (s.saturating_sub(slack), e + slack);
            let mut own = GridMask::empty(self.grid);
            for (j, &i) in self.cells.iter().enumerate() {
                if reliable[j] && (a..=b).contains(&u64::from(self.at[j])) {
                    own.set(i as usize);
                }
            }
            for (el, _) in grouped.iter_mut() {
                el.mask = el.mask.minus(&own);
            }
            mask.union_with(&own);
            let first = own
                .cells()
                .filter_map(|i| self.cells.binary_search(&(i as u32)).ok())
                .map(|j| u64::from(self.at[j]))
                .min()
                .map_or(s, |f| f.min(s));
            let at = grouped.partition_point(|(el, _)| el.first_frame <= first);
            out.push(GridStroke {
                mask: mask.clone(),
                first_frame: first,
                last_frame: e,
            });
            grouped.insert(
                at,
                (
                    GridElement {
                        mask,
                        keyframe: e,
                        strokes: 1,
                        first_frame: first,
                        last_frame: e,
                        parts: Vec::new(),
                    },
                    e + 1,
                ),
            );
        }
        out
    }
}

/// The cells of `set`'s pieces (8-connected) that come within `reach` cells of `mask`.
fn pieces_near(set: &GridMask, mask: &GridMask, reach: usize) -> Vec<usize> {
    let (w, h) = (set.width, set.height);
    // Steps from `mask` (8-connected), up to `reach`.
    let mut dist = vec![usize::MAX; w * h];
    let mut queue: std::collections::VecDeque<usize> = mask.cells().collect();
    for &i in &queue {
        dist[i] = 0;
    }
    while let Some(i) = queue.pop_front() {
        if dist[i] >= reach {
            continue;
        }
        for n in set.neighbours(i, 1) {
            if dist[n] == usize::MAX {
                dist[n] = dist[i] + 1;
                queue.push_back(n);
            }
        }
    }
    set.components()
        .into_iter()
        .filter(|piece| piece.iter().any(|&i| dist[i] <= reach))
        .flatten()
        .collect()
}

/// Cells of `set` reachable from `mask` through `set` (8-connected) in at most `reach` steps,
/// if at least `min` are: the old ink an element darkened is next to its own ink, and a
/// darkened run far from it (a pale neighbour's flicker) is not its.
fn grow_into(set: &[bool], mask: &GridMask, reach: usize, min: usize) -> Vec<usize> {
    let neighbours = |i: usize| mask.neighbours(i, 1);
    let mut seen = vec![false; set.len()];
    let mut frontier: Vec<usize> = (0..set.len())
        .filter(|&i| set[i] && mask.near(i, 1))
        .collect();
    for &i in &frontier {
        seen[i] = true;
    }
    let mut out = frontier.clone();
    for _ in 1..reach {
        let mut next = Vec::new();
        for &i in &frontier {
            for j in neighbours(i) {
                if set[j] && !seen[j] {
                    seen[j] = true;
                    next.push(j);
                }
            }
        }
        if next.is_empty() {
            break;
        }
        out.extend(&next);
        frontier = next;
    }
    if out.len() >= min { out } else { Vec::new() }
}

/// Per-frame records in a temporary file: each ink cell's brightness relative to the paper
/// (0 = unseen), then each occlusion cell's count of dark bare-paper pixels, then a bit per ink
/// cell set where its paper light was faint ([`ArrivalParams::log_shade_ratio`]). Without a
/// temporary folder the method still runs, picking keyframes at completion and skipping the
/// darkening step.
struct Log {
    writer: Option<std::io::BufWriter<std::fs::File>>,
    file: Option<std::fs::File>,
    cells: usize,
    occ: usize,
}

impl Log {
    fn new(cells: usize, occ: usize) -> Self {
        Self {
            writer: tempfile::tempfile().ok().map(std::io::BufWriter::new),
            file: None,
            cells,
            occ,
        }
    }

    fn faint_len(&self) -> usize {
        self.cells.div_ceil(8)
    }

    fn append(&mut self, cells: &[u8], occ: &[u8], faint: &[u8]) {
        use std::io::Write;
        if let Some(w) = self.writer.as_mut()
            && w.write_all(cells)
                .and_then(|()| w.write_all(occ))
                .and_then(|()| w.write_all(faint))
                .is_err()
        {
            self.writer = None;
        }
    }

    /// Ends writing; from now on records can be read.
    fn seal(&mut self) {
        self.file = self.writer.take().and_then(|w| w.into_inner().ok());
    }

    /// One frame's record: the cells' readings, the occlusion counts and the faint bits.
    fn read_all(&mut self, frame: u64) -> Option<(Vec<u8>, Vec<u8>, Vec<u8>)> {
        use std::io::{Read, Seek, SeekFrom};
        let (cells, occ, faint) = (self.cells, self.occ, self.faint_len());
        let f = self.file.as_mut()?;
        let size = (cells + occ + faint) as u64;
        f.seek(SeekFrom::Start(frame * size)).ok()?;
        let mut buf = vec![0; cells + occ + faint];
        f.read_exact(&mut buf).ok()?;
        let bits = buf.split_off(cells + occ);
        let occ = buf.split_off(cells);
        Some((buf, occ, bits))
    }

    fn read(&mut self, frame: u64) -> Option<(Vec<u8>, Vec<u8>)> {
        self.read_all(frame).map(|(cells, occ, _)| (cells, occ))
    }

    /// Reads the records for cells that open one by one: each of `pending` (an ink cell, the
    /// frame from which on it is open, its state) is handed to `step` with every record after
    /// that frame, as the frame's number `t` (from 1), its cells' readings and which occlusion
    /// cells `occlusion` finds hidden, while `step` says it stays open. Ends when no cell is
    /// open or pending, or after `frames` records; returns the cells still open then.
    fn sweep<T>(
        &mut self,
        occlusion: &Occlusion,
        frames: u32,
        mut pending: Vec<(usize, u32, T)>,
        mut step: impl FnMut(u32, &[u8], &[bool], usize, &mut T) -> bool,
    ) -> Vec<(usize, T)> {
        pending.sort_unstable_by_key(|p| std::cmp::Reverse(p.1));
        let mut open: Vec<(usize, T)> = Vec::new();
        for f in 0..frames {
            let t = f + 1;
            while pending.last().is_some_and(|p| p.1 < t) {
                open.extend(pending.pop().map(|(j, _, state)| (j, state)));
            }
            if open.is_empty() {
                if pending.is_empty() {
                    break;
                }
                continue;
            }
            let Some((cells, occ)) = self.read(u64::from(f)) else {
                break;
            };
            let hidden = occlusion.hidden(&occ);
            open.retain_mut(|(j, state)| step(t, &cells, &hidden, *j, state));
        }
        open
    }
}

/// What the arrival method proposes.
pub struct Outcome {
    pub elements: Vec<GridElement>,
    pub candidates: Vec<crate::scene::KeyframeCandidate>,
    /// Per grid cell, when its ink arrived (`None`: no element's ink).
    pub arrival: Vec<Option<u64>>,
    /// The strokes found, before they were grouped into elements.
    pub strokes: Vec<GridStroke>,
    /// Per grid cell, the interval its ink arrived in: from the last frame the cell was seen
    /// bare with nothing over it to the first frame its ink was seen (`None`: no timed ink).
    pub intervals: Vec<Option<(u64, u64)>>,
}

impl Outcome {
    /// The outcome of a method fed every `stride`-th frame, numbered in the video's frames
    /// (the candidates are already).
    fn in_video_frames(mut self, stride: u64) -> Self {
        if stride == 1 {
            return self;
        }
        let f = |v: &mut u64| *v *= stride;
        for e in &mut self.elements {
            f(&mut e.keyframe);
            f(&mut e.first_frame);
            f(&mut e.last_frame);
            for p in &mut e.parts {
                f(&mut p.first_frame);
                f(&mut p.keyframe);
            }
        }
        for s in &mut self.strokes {
            f(&mut s.first_frame);
            f(&mut s.last_frame);
        }
        for a in self.arrival.iter_mut().flatten() {
            f(a);
        }
        for (since, seen) in self.intervals.iter_mut().flatten() {
            f(since);
            f(seen);
        }
        self
    }
}

/// Runs of frames with arrivals: `(first, last)` frame, splitting at gaps longer than `gap`
/// frames at the video's nominal rate, as `span(a, b)` measures the time between frames (see
/// [`Clock::span`]). Runs holding fewer than `min_cells` cells in all are dropped as noise.
#[must_use]
pub fn bursts(
    hist: &[usize],
    min_count: usize,
    (gap, span): (usize, impl Fn(usize, usize) -> f64),
    min_cells: usize,
) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut cur: Option<(usize, usize, usize)> = None;
    for (t, &c) in hist.iter().enumerate() {
        if c < min_count {
            continue;
        }
        cur = match cur {
            Some((s, e, n)) if span(e, t) <= gap as f64 => Some((s, t, n + c)),
            Some(run) => {
                out.push(run);
                Some((t, t, c))
            }
            None => Some((t, t, c)),
        };
    }
    out.extend(cur);
    out.into_iter()
        .filter(|r| r.2 >= min_cells.max(1))
        .map(|(s, e, _)| (s, e))
        .collect()
}

/// Per frame, the cells that arrived in it as part of a front: a piece of at least
/// `min_cells` 8-adjacent cells each arriving within `within` frames of a neighbour (none with
/// `min_cells` 0). `at` is each grid cell's arrival, `None` for no timed ink.
fn fronts(at: &[Option<u32>], grid: Grid, within: u32, min_cells: usize) -> Vec<Vec<usize>> {
    let frames = at.iter().flatten().max().map_or(0, |&t| t as usize + 1);
    let mut out = vec![Vec::new(); frames];
    if min_cells == 0 {
        return out;
    }
    let timed = GridMask::from_fn(grid.width, grid.height, |x, y| {
        at[y * grid.width + x].is_some()
    });
    let arrived = |i: usize| at[i].unwrap_or(0);
    let near = |i: usize| {
        timed
            .neighbours(i, 1)
            .filter(move |&n| arrived(n).abs_diff(arrived(i)) <= within)
    };
    // Largest first: the rest are smaller than a front.
    for piece in timed.pieces_by(near) {
        if piece.len() < min_cells {
            break;
        }
        for i in piece {
            out[arrived(i) as usize].push(i);
        }
    }
    out
}

/// How a burst is split at a quiet spell of its fronts ([`ArrivalParams::front_cells`]).
struct Quiet {
    /// A spell longer than this many frames splits (the stroke gap)…
    gap: usize,
    /// …between pieces whose fronts hold this many cells each…
    min_cells: usize,
    /// …unless the fronts after it go on from those before it across older ink, along a line
    /// of at most this many cells over ink only: the brush crossed an older stem, its ink
    /// already there, and painted on.
    reach: usize,
}

impl Quiet {
    /// `bursts` split where their fronts fall quiet; `span(a, b)` is the time between frames.
    fn split(
        &self,
        bursts: Vec<(usize, usize)>,
        fronts: &[Vec<usize>],
        at: &[Option<u32>],
        ink: &[bool],
        grid: Grid,
        span: impl Fn(usize, usize) -> f64,
    ) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for (s, e) in bursts {
            // Runs of frames with fronts, with the front cells each holds.
            let mut runs: Vec<(usize, usize, usize)> = Vec::new();
            for (t, f) in fronts.iter().enumerate().take(e + 1).skip(s) {
                if f.is_empty() {
                    continue;
                }
                match runs.last_mut() {
                    Some(r) if span(r.1, t) <= self.gap as f64 => *r = (r.0, t, r.2 + f.len()),
                    _ => runs.push((t, t, f.len())),
                }
            }
            let mut pieces: Vec<(usize, usize, usize)> = Vec::new();
            for r in runs {
                match pieces.last_mut() {
                    Some(p)
                        if p.2 < self.min_cells
                            || r.2 < self.min_cells
                            || self.goes_on(fronts, at, ink, grid, (p.1, r.0)) =>
                    {
                        *p = (p.0, r.1, p.2 + r.2);
                    }
                    _ => pieces.push(r),
                }
            }
            let last = pieces.len().saturating_sub(1);
            if last == 0 {
                out.push((s, e));
                continue;
            }
            for (k, p) in pieces.iter().enumerate() {
                out.push((
                    if k == 0 { s } else { p.0 },
                    if k == last { e } else { p.1 },
                ));
            }
        }
        out
    }

    /// Whether the fronts from frame `b` go on from those up to frame `a` across older ink
    /// (arrived before `a`'s stroke gap): a line of at most [`Self::reach`] cells from one of
    /// the first to one of the second, over ink only and crossing some of that older ink.
    fn goes_on(
        &self,
        fronts: &[Vec<usize>],
        at: &[Option<u32>],
        ink: &[bool],
        grid: Grid,
        (a, b): (usize, usize),
    ) -> bool {
        let older = a.saturating_sub(self.gap) as u32;
        let before: Vec<usize> = fronts[a.saturating_sub(self.gap)..=a].concat();
        let after: Vec<usize> = fronts[b..=(b + self.gap).min(fronts.len() - 1)].concat();
        let w = grid.width;
        let xy = |i: usize| ((i % w) as i64, (i / w) as i64);
        before.iter().any(|&p| {
            let (px, py) = xy(p);
            after.iter().any(|&q| {
                let (qx, qy) = xy(q);
                let n = (qx - px).abs().max((qy - py).abs());
                if n > self.reach as i64 {
                    return false;
                }
                let line = (0..=n).map(|k| {
                    let (x, y) = (px + (qx - px) * k / n.max(1), py + (qy - py) * k / n.max(1));
                    y as usize * w + x as usize
                });
                let mut crossed = false;
                for i in line {
                    if !ink[i] {
                        return false;
                    }
                    crossed |= at[i].is_some_and(|t| t < older);
                }
                crossed
            })
        })
    }
}

/// The edge of older ink that a change of light darkened reads as ink arriving late, and
/// comes out as cells of a later burst cut off from its stroke. A piece of one burst's labels
/// (4-connected) every cell of which lies between ink of an earlier burst and bare paper is
/// that older ink's rim: it takes the label of the older ink it touches most (the lowest of
/// equals). A later stroke's own ink is whole or crosses the older ink, and has cells that
/// touch only its own. `starts[b]` is burst `b`'s first frame. Returns each rim with the
/// burst it was in and the one it goes to.
fn rims_to_older(
    label: &[u32],
    starts: &[usize],
    is_ink: &[bool],
    grid: Grid,
) -> Vec<(Vec<usize>, u32, u32)> {
    let (w, h) = (grid.width, grid.height);
    let mut bursts = vec![GridMask::empty(grid); starts.len()];
    for (i, &l) in label.iter().enumerate().filter(|(_, l)| **l != u32::MAX) {
        bursts[l as usize].set(i);
    }
    let mut moves = Vec::new();
    for piece in bursts.iter().flat_map(GridMask::side_components) {
        let b = label[piece[0]];
        let mut votes: Vec<(u32, usize)> = Vec::new();
        let rim = piece.iter().all(|&i| {
            let mut bare = false;
            let mut older = None;
            for n in side_neighbours(i, w, h) {
                let l = label[n];
                if !is_ink[n] {
                    bare = true;
                } else if l != u32::MAX && starts[l as usize] < starts[b as usize] {
                    older = Some(l);
                }
            }
            if let Some(o) = older.filter(|_| bare) {
                match votes.iter_mut().find(|v| v.0 == o) {
                    Some(v) => v.1 += 1,
                    None => votes.push((o, 1)),
                }
            }
            bare && older.is_some()
        });
        if !rim {
            continue;
        }
        if let Some(&(o, _)) = votes
            .iter()
            .max_by_key(|(l, c)| (*c, std::cmp::Reverse(*l)))
        {
            moves.push((piece, b, o));
        }
    }
    moves
}

/// Gives unlabelled ink cells the label of the nearest labelled ink cell they connect to.
fn fill_labels(label: &mut [u32], ink: &[bool], w: usize, h: usize) {
    let mut queue: std::collections::VecDeque<usize> = (0..label.len())
        .filter(|&i| ink[i] && label[i] != u32::MAX)
        .collect();
    while let Some(i) = queue.pop_front() {
        for j in side_neighbours(i, w, h) {
            if ink[j] && label[j] == u32::MAX {
                label[j] = label[i];
                queue.push_back(j);
            }
        }
    }
}

/// A stroke left with fewer than `min_cells` cells once more of it went to older strokes as
/// rims (`rimmed[k]` cells) than is left, ink the arm hid that was most of it an older leaf's
/// rim, is no stroke: its cells join the stroke of at least `min_cells` they touch most
/// (8-connected; the earliest of equals), whose timing stays its own. A stroke touching none
/// stays.
fn fold_rimmed(strokes: &mut [Stroke], rimmed: &[usize], min_cells: usize) {
    for k in 0..strokes.len() {
        let n = strokes[k].mask.count();
        if n == 0 || n >= min_cells || rimmed[k] <= n {
            continue;
        }
        let small = &strokes[k].mask;
        let best = strokes
            .iter()
            .enumerate()
            .filter(|(o, s)| *o != k && s.mask.count() >= min_cells)
            .map(|(o, s)| (small.cells().filter(|&i| s.mask.near(i, 1)).count(), o))
            .filter(|(t, _)| *t > 0)
            .max_by_key(|&(t, o)| (t, std::cmp::Reverse(o)));
        if let Some((_, o)) = best {
            let cells: Vec<usize> = strokes[k].mask.cells().collect();
            for i in cells {
                strokes[o].mask.data[i] = 255;
                strokes[k].mask.data[i] = 0;
            }
        }
    }
}

/// A burst left with fewer than `min_cells` cells once its hidden ink went back to earlier
/// strokes (a tip's last cells, seen late) is no stroke: its cells take their neighbours'
/// labels, as noise does.
fn dissolve_small(label: &mut [u32], bursts: usize, min_cells: usize, ink: &[bool], grid: Grid) {
    let mut count = vec![0usize; bursts];
    for &l in label.iter().filter(|l| **l != u32::MAX) {
        count[l as usize] += 1;
    }
    if count.iter().all(|&c| c >= min_cells) {
        return;
    }
    for l in label.iter_mut() {
        if *l != u32::MAX && count[*l as usize] < min_cells {
            *l = u32::MAX;
        }
    }
    fill_labels(label, ink, grid.width, grid.height);
}

/// One stroke: its cells, its time span, and where it started and ended.
#[derive(Clone, Debug)]
struct Stroke {
    mask: GridMask,
    first: u64,
    last: u64,
    /// The latest arrival among its own cells (within the tail slack), past `last`'s quantile:
    /// the tip's last cells. The element is complete only after it.
    latest: u64,
    /// Centroids of its earliest and latest 15 % of cells.
    start: (f64, f64),
    end: (f64, f64),
    /// Typical half-width (grid px).
    half_width: f64,
}

/// Every ink cell's label and arrival, as strokes are cut from them.
struct Cells<'a> {
    /// Per grid cell, its burst (`u32::MAX`: none).
    label: &'a [u32],
    /// The ink cells' grid indices, and parallel to them their arrival frames.
    ink: &'a [u32],
    at: &'a [u32],
}

impl Stroke {
    /// Burst `b` (frames `span`) as a stroke: its cells, and its real end from its own cells
    /// that arrived up to `slack` frames later.
    fn from_label(
        cells: &Cells,
        b: u32,
        grid: Grid,
        span: (u64, u64),
        (slack, clock): (u64, &Clock),
        p: &ArrivalParams,
    ) -> Self {
        let (first, last) = span;
        let label = cells.label;
        let mut mask = GridMask::empty(grid);
        for (i, l) in label.iter().enumerate() {
            if *l == b {
                mask.data[i] = 255;
            }
        }
        let mut timed: Vec<(u32, usize)> = cells
            .ink
            .iter()
            .zip(cells.at)
            .filter(|(i, _)| label[**i as usize] == b)
            .map(|(i, t)| (*t, *i as usize))
            .collect();
        timed.sort_unstable();
        let centroid = |s: &[(u32, usize)]| -> (f64, f64) {
            let n = s.len().max(1) as f64;
            (
                s.iter().map(|(_, i)| (i % grid.width) as f64).sum::<f64>() / n,
                s.iter().map(|(_, i)| (i / grid.width) as f64).sum::<f64>() / n,
            )
        };
        let k = ((timed.len() as f64 * p.end_share) as usize)
            .max(1)
            .min(timed.len());
        let area = mask.count() as f64;
        let span = {
            let (a, b) = (centroid(&timed[..k]), centroid(&timed[timed.len() - k..]));
            (a.0 - b.0).hypot(a.1 - b.1).max(1.0)
        };
        // A burst ends when too few cells arrive per frame, which is too early for a tapering
        // tip; the stroke's own cells that arrived soon after say when it really ended.
        let own: Vec<u64> = timed
            .iter()
            .map(|t| u64::from(t.0))
            .filter(|&t| t >= first && clock.span(last, t) <= slack as f64)
            .collect();
        let latest = own.last().copied().unwrap_or(last).max(last);
        let last = own
            .get((own.len().saturating_sub(1) as f64 * p.tail_quantile) as usize)
            .copied()
            .unwrap_or(last)
            .max(last);
        Self {
            start: centroid(&timed[..k]),
            end: centroid(&timed[timed.len() - k..]),
            half_width: (area / span / 2.0).max(1.0),
            mask,
            first,
            last,
            latest,
        }
    }
}

/// Consecutive strokes that make one element.
struct Group {
    strokes: Vec<Stroke>,
}

/// Groups strokes into elements: a stroke that starts soon after, and right where, the previous
/// one ended (or far nearer its end than its start), while the hand stayed there, is its
/// continuation (a turning leaf painted in two strokes). `hand_stayed[k]` is the share of the
/// gap before stroke `k + 1` in which the hand was near the end of stroke `k`: between
/// elements the hand goes to the ink dish.
fn group(strokes: &[Stroke], hand_stayed: &[f64], p: &ArrivalParams, clock: &Clock) -> Vec<Group> {
    let mut out: Vec<Group> = Vec::new();
    for (k, s) in strokes.iter().enumerate() {
        if let Some(g) = out.last_mut() {
            let prev = g.strokes.last().expect("a group has strokes");
            let stayed = k
                .checked_sub(1)
                .and_then(|k| hand_stayed.get(k))
                .is_some_and(|h| *h >= p.merge_hand_share);
            let soon =
                clock.span(prev.last, s.first).max(0.0) <= p.merge_gap_s * clock.fps && stayed;
            let reach = p.merge_reach * 2.0 * prev.half_width.max(s.half_width);
            let from_end = (s.start.0 - prev.end.0).hypot(s.start.1 - prev.end.1);
            let from_start = (s.start.0 - prev.start.0).hypot(s.start.1 - prev.start.1);
            let near = from_end <= reach || from_end <= p.merge_end_ratio * from_start;
            if p.merge && soon && near && prev.mask.touches(&s.mask) {
                g.strokes.push(s.clone());
                continue;
            }
        }
        out.push(Group {
            strokes: vec![s.clone()],
        });
    }
    out
}

/// Per candidate frame: the frame and how many dark bare-paper pixels lie near the element.
type Window = Vec<(u64, u32)>;

impl Group {
    /// The element, and the first frame after its strokes' latest own ink: the element is
    /// complete from there (its `last_frame` is earlier, the tail quantile's).
    fn into_element(self, grid: Grid) -> (GridElement, u64) {
        let mut mask = GridMask::empty(grid);
        for s in &self.strokes {
            mask.union_with(&s.mask);
        }
        let first = self.strokes.first().map_or(0, |s| s.first);
        let done = self.strokes.last().map_or(0, |s| s.last);
        let complete = self.strokes.iter().map(|s| s.latest + 1).max().unwrap_or(0);
        let parts = if self.strokes.len() > 1 {
            self.strokes
                .iter()
                .map(|s| super::grid::GridPart {
                    mask: s.mask.clone(),
                    first_frame: s.first,
                    keyframe: s.last,
                })
                .collect()
        } else {
            Vec::new()
        };
        (
            GridElement {
                mask,
                keyframe: done,
                strokes: self.strokes.len() as u32,
                first_frame: first,
                last_frame: done,
                parts,
            },
            complete.max(done),
        )
    }
}

/// The keyframe: the least occluded frame between the element's completion and the next
/// element's first ink (the earliest of equals), and the other frames considered, as
/// candidates with their reasons. Frames are those pushed, every `stride`-th of the video's:
/// the keyframe is returned in them, the candidates in the video's.
fn pick_keyframe(
    window: &Window,
    next_first: u64,
    done: u64,
    alternatives: usize,
    stride: u64,
) -> (u64, Vec<crate::scene::KeyframeCandidate>) {
    use crate::scene::{DropStage, KeyframeCandidate};
    let usable: Vec<&(u64, u32)> = window.iter().filter(|(f, _)| *f < next_first).collect();
    let Some(best) = usable
        .iter()
        .min_by_key(|(f, o)| (*o, *f))
        .copied()
        .copied()
    else {
        let f = window.first().map_or(done, |w| w.0);
        return (
            f,
            vec![KeyframeCandidate {
                frame: f * stride,
                pixels: 0,
                dropped_by: None,
                reason: "complete only as the next element begins".into(),
            }],
        );
    };
    // Report a handful of frames across the window so the curator sees the alternatives.
    let step = (usable.len() / alternatives.max(1)).max(1);
    let mut cands: Vec<KeyframeCandidate> = usable
        .iter()
        .step_by(step)
        .filter(|(f, _)| *f != best.0)
        .map(|(f, o)| KeyframeCandidate {
            frame: *f * stride,
            pixels: u64::from(*o),
            dropped_by: Some(DropStage::Occluded),
            reason: if *o == best.1 {
                format!(
                    "as clear as frame {} ({o} occluding px near the element), which comes first",
                    best.0 * stride
                )
            } else {
                format!(
                    "{o} occluding px near the element vs {} in frame {}",
                    best.1,
                    best.0 * stride
                )
            },
        })
        .collect();
    cands.push(KeyframeCandidate {
        frame: best.0 * stride,
        pixels: u64::from(best.1),
        dropped_by: None,
        reason: format!(
            "least occluded frame between completion and the next element ({} px)",
            best.1
        ),
    });
    cands.sort_by_key(|c| c.frame);
    (best.0, cands)
}

/// Where a later element crossed older ink wider than it, the older ink cut it in pieces
/// (8-connected): the straight lines across only older ink between two of its pieces, each
/// of at least [`ArrivalParams::crossing_piece_cells`] and within
/// [`ArrivalParams::crossing_max_run`], are the crossing, when they cross the older ink's
/// own run at [`ArrivalParams::crossing_angle`] or more. A later element laid along an older
/// one meets it in pieces too, but along it.
fn fill_crossing_pieces(elements: &mut [GridElement], p: &ArrivalParams) {
    if p.crossing_piece_cells == 0 {
        return;
    }
    let max2 = (p.crossing_max_run * p.crossing_max_run) as i64;
    for k in 1..elements.len() {
        let (older, rest) = elements.split_at_mut(k);
        let new = &mut rest[0].mask;
        let (w, h) = (new.width, new.height);
        let mut old = GridMask::new(w, h);
        for e in older.iter() {
            old.union_with(&e.mask);
        }
        let old = old.minus(new);
        let mut piece = vec![usize::MAX; w * h];
        for (n, cells) in new.components().iter().enumerate() {
            if cells.len() >= p.crossing_piece_cells {
                for &i in cells {
                    piece[i] = n;
                }
            }
        }
        // The pieces' cells beside older ink, and where each lies.
        let rim: Vec<(usize, i64, i64)> = new
            .cells()
            .filter(|&i| {
                piece[i] != usize::MAX && side_neighbours(i, w, h).any(|n| old.data[n] != 0)
            })
            .map(|i| (i, (i % w) as i64, (i / w) as i64))
            .collect();
        let mut fill = Vec::new();
        for (r, &(a, ax, ay)) in rim.iter().enumerate() {
            for &(b, bx, by) in &rim[r + 1..] {
                let (dx, dy) = (bx - ax, by - ay);
                if piece[a] == piece[b] || dx * dx + dy * dy > max2 {
                    continue;
                }
                let steps = dx.abs().max(dy.abs());
                let line: Vec<usize> = (1..steps)
                    .map(|s| {
                        let x = ax + (dx * s + steps / 2).div_euclid(steps);
                        let y = ay + (dy * s + steps / 2).div_euclid(steps);
                        y as usize * w + x as usize
                    })
                    .filter(|&i| new.data[i] == 0)
                    .collect();
                if !line.is_empty()
                    && line.iter().all(|&i| old.data[i] != 0)
                    && crossing_angle(&old, (ax, ay), (bx, by)) >= p.crossing_angle
                {
                    fill.extend(line);
                }
            }
        }
        for i in fill {
            new.data[i] = 255;
        }
    }
}

/// The angle (degrees, 0–90) between the line `a`→`b` and the run of `old` around its middle:
/// the principal axis of `old`'s cells within 8 cells of it.
fn crossing_angle(old: &GridMask, a: (i64, i64), b: (i64, i64)) -> f64 {
    let (mx, my) = (i64::midpoint(a.0, b.0), i64::midpoint(a.1, b.1));
    let (mut n, mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for y in my - 8..=my + 8 {
        for x in mx - 8..=mx + 8 {
            if old.at(x, y) {
                let (fx, fy) = (x as f64, y as f64);
                n += 1.0;
                sx += fx;
                sy += fy;
                sxx += fx * fx;
                syy += fy * fy;
                sxy += fx * fy;
            }
        }
    }
    if n < 2.0 {
        return 90.0;
    }
    let (cx, cy) = (sx / n, sy / n);
    let (vxx, vyy, vxy) = (sxx / n - cx * cx, syy / n - cy * cy, sxy / n - cx * cy);
    let axis = 0.5 * (2.0 * vxy).atan2(vxx - vyy);
    let line = ((b.1 - a.1) as f64).atan2((b.0 - a.0) as f64);
    let off = (line - axis).rem_euclid(std::f64::consts::PI);
    off.min(std::f64::consts::PI - off).to_degrees()
}

/// Where a later element crosses an earlier one, the crossing arrived with the earlier one;
/// give it to the later element too, closing its gap across the older ink it crossed.
fn fill_crossings(elements: &mut [GridElement], max_run: usize) {
    for k in 1..elements.len() {
        let (older, rest) = elements.split_at_mut(k);
        let new = &mut rest[0];
        let mut older_ink = GridMask::new(new.mask.width, new.mask.height);
        for e in older.iter() {
            older_ink.union_with(&e.mask);
        }
        let gaps = crossing_gaps(&new.mask, &older_ink, max_run);
        for i in gaps {
            new.mask.data[i] = 255;
        }
    }
}

/// Gives each element the older ink side by side with its own cells, and each older element
/// the later element's cells beside its own, weighted so that the scan projection's bilinear
/// inflation (a cell on where it reads at least half) puts the element's edge `share` of a
/// cell into it ([`ArrivalParams::shared_edge`]). The grid counts such a cell as the
/// element's; only its weight differs.
fn share_edges(elements: &mut [GridElement], share: f64) {
    if share <= 0.0 || elements.is_empty() {
        return;
    }
    // Between an own cell's centre (255) and the shared cell's (w), the edge lies where the
    // interpolation crosses 128: 127 / (255 − w) of a cell out, half a cell plus `share`.
    let w = (255.0 - 127.0 / (0.5 + share.min(0.5)))
        .round()
        .clamp(1.0, 255.0) as u8;
    let (gw, gh) = (elements[0].mask.width, elements[0].mask.height);
    let owns: Vec<GridMask> = elements.iter().map(|e| e.mask.clone()).collect();
    let mut older = GridMask::new(gw, gh);
    for k in 0..elements.len() {
        // The first element has no older ink, so it is left as it is.
        let own = &owns[k];
        for i in own.cells() {
            for n in side_neighbours(i, gw, gh) {
                if own.data[n] == 0 && older.data[n] != 0 {
                    elements[k].mask.data[n] = w;
                    // And the older element this cell is of holds the later cell beside it.
                    for (older_own, older_el) in owns[..k].iter().zip(&mut *elements) {
                        if older_own.data[n] != 0 && older_el.mask.data[i] == 0 {
                            older_el.mask.data[i] = w;
                        }
                    }
                }
            }
        }
        older.union_with(own);
    }
}

/// Older-ink cells lying between two parts of `new` along a straight run (horizontal,
/// vertical or diagonal) of older ink no longer than `max_run`: the gap a crossing leaves.
fn crossing_gaps(new: &GridMask, older: &GridMask, max_run: usize) -> Vec<usize> {
    let (w, h) = (new.width, new.height);
    let (on, old) = (|x, y| new.at(x, y), |x, y| older.at(x, y));
    let mut out = Vec::new();
    for i in 0..w * h {
        if new.data[i] != 0 || older.data[i] == 0 {
            continue;
        }
        let (x, y) = ((i % w) as i64, (i / w) as i64);
        // Walk across older ink until the new stroke resumes (Some(steps)) or bare paper shows.
        let reach = |sx: i64, sy: i64| -> Option<usize> {
            for s in 1..=max_run as i64 {
                let (px, py) = (x + sx * s, y + sy * s);
                if on(px, py) {
                    return Some(s as usize);
                }
                if !old(px, py) {
                    return None;
                }
            }
            None
        };
        let hits = [(1, 0), (0, 1), (1, 1), (1, -1)]
            .iter()
            .filter(|(dx, dy)| matches!((reach(*dx, *dy), reach(-dx, -dy)), (Some(a), Some(b)) if a + b <= max_run))
            .count();
        // New ink on both sides of a short run of older ink: the crossing.
        if hits >= 1 {
            out.push(i);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(w: usize, h: usize) -> Grid {
        Grid {
            width: w,
            height: h,
            scale: 1,
        }
    }

    fn mask(g: Grid, f: impl Fn(usize, usize) -> bool) -> GridMask {
        GridMask::from_fn(g.width, g.height, f)
    }

    /// `ink` as dark ink the scan is sure of.
    fn sure(ink: &GridMask) -> InkCells {
        InkCells {
            sure: ink.clone(),
            doubtful: GridMask::new(ink.width, ink.height),
            darkening: vec![0.8; ink.data.len()],
        }
    }

    /// `frames` frames of bare paper (200) on `g`, with ink (50) where `inked(x, y, frame)`.
    fn paint(a: &mut Arrival, g: Grid, frames: u32, inked: impl Fn(usize, usize, u32) -> bool) {
        for t in 0..frames {
            let grey: Vec<u8> = (0..g.len())
                .map(|i| {
                    if inked(i % g.width, i / g.width, t) {
                        50
                    } else {
                        200
                    }
                })
                .collect();
            a.push_cells(&grey, &vec![200; g.len()]);
        }
    }

    /// Row 2's intervals, cell by cell, on a 16 × 5 sheet that is all ink (so no bare paper
    /// shows an occluder), over `frames` frames in which cell `(x, y)` reads `grey(x, y, t)`
    /// on paper of `paper(t)`.
    fn row_intervals(
        params: &ArrivalParams,
        frames: u32,
        grey: impl Fn(usize, usize, u32) -> u8,
        paper: impl Fn(u32) -> u8,
    ) -> Vec<(u64, u64)> {
        let intervals = row_outcome(params, frames, grey, paper).intervals;
        intervals[2 * 16..3 * 16]
            .iter()
            .map(|iv| iv.expect("the row's cells are timed"))
            .collect()
    }

    /// What the method proposes for a 16 × 5 grid of ink read `grey(x, y, t)` in frame `t`
    /// of `frames`, on paper of `paper(t)` (30 fps).
    fn row_outcome(
        params: &ArrivalParams,
        frames: u32,
        grey: impl Fn(usize, usize, u32) -> u8,
        paper: impl Fn(u32) -> u8,
    ) -> Outcome {
        let g = grid(16, 5);
        let all = mask(g, |_, _| true);
        let params = ArrivalParams {
            min_burst_cells: 1,
            ..*params
        };
        let mut a = Arrival::new(g, &sure(&all), &all, params);
        for t in 0..frames {
            let row: Vec<u8> = (0..g.len())
                .map(|i| grey(i % g.width, i / g.width, t))
                .collect();
            a.push_cells(&row, &vec![paper(t); g.len()]);
        }
        a.finish_stream(&Clock::constant(30.0))
    }

    #[test]
    fn bursts_split_at_quiet_gaps_and_drop_noise() {
        let hist = [0, 5, 6, 0, 4, 0, 0, 0, 0, 7, 8, 0, 0, 0, 0, 0, 1, 0];
        let frames = |a: usize, b: usize| b as f64 - a as f64;
        assert_eq!(bursts(&hist, 2, (2, frames), 3), vec![(1, 4), (9, 10)]);
        // Timed by a clock on which frames 4 to 9 are a moment apart, they are one burst.
        let squeezed = |a: usize, b: usize| if a == 4 && b == 9 { 1.0 } else { frames(a, b) };
        assert_eq!(bursts(&hist, 2, (2, squeezed), 3), vec![(1, 10)]);
    }

    /// Arrivals on a 30 × 10 grid: `(x, y, frame)` for each timed cell.
    fn timed(cells: impl IntoIterator<Item = (usize, usize, u32)>) -> Vec<Option<u32>> {
        let mut at = vec![None; 300];
        for (x, y, t) in cells {
            at[y * 30 + x] = Some(t);
        }
        at
    }

    #[test]
    fn a_burst_held_together_by_stray_cells_splits_where_its_fronts_fall_quiet() {
        // Stroke A along row 2 (frames 10–23), stroke B along row 7 (30–43): the brush went
        // straight on, and a stray cell a frame in between (24–29) joins them in one burst.
        let g = grid(30, 10);
        let a = (0..14).map(|x| (x, 2, 10 + x as u32));
        let b = (0..14).map(|x| (x, 7, 30 + x as u32));
        let strays = (24..30).map(|t| (16 + (t as usize - 24) * 2, 5, t));
        let at = timed(a.chain(b).chain(strays));
        let ink: Vec<bool> = at.iter().map(Option::is_some).collect();
        let frames = |a: usize, b: usize| b as f64 - a as f64;
        let quiet = Quiet {
            gap: 3,
            min_cells: 5,
            reach: 24,
        };
        let split = |min_cells| {
            let fronts = fronts(&at, g, 1, min_cells);
            quiet.split(vec![(10, 43)], &fronts, &at, &ink, g, frames)
        };
        assert_eq!(split(5), vec![(10, 23), (30, 43)]);
        // The stray cells are no front: with every cell one, the burst stays whole.
        assert_eq!(split(1), vec![(10, 43)]);
        assert_eq!(split(0), vec![(10, 43)]);
    }

    #[test]
    fn a_stroke_quiet_while_it_crosses_older_ink_is_not_split() {
        // A stem along row 4 crosses an older leaf (x 12–17, painted at frame 2): its fronts
        // fall quiet from 21 to 34 while the brush goes over ink already there.
        let g = grid(30, 10);
        let stem = (0..30)
            .filter(|x| !(12..18).contains(x))
            .map(|x| (x, 4, if x < 12 { 10 + x as u32 } else { 16 + x as u32 }));
        let leaf = (12..18).flat_map(|x| (1..8).map(move |y| (x, y, 2)));
        let at = timed(stem.chain(leaf));
        let quiet = Quiet {
            gap: 3,
            min_cells: 5,
            reach: 24,
        };
        let fronts = fronts(&at, g, 1, 5);
        let frames = |a: usize, b: usize| b as f64 - a as f64;
        let ink: Vec<bool> = at.iter().map(Option::is_some).collect();
        let bursts = vec![(2, 2), (10, 45)];
        assert_eq!(
            quiet.split(bursts.clone(), &fronts, &at, &ink, g, frames),
            bursts
        );
        // With bare paper where the leaf was, the brush lifted: two strokes.
        let bare: Vec<bool> = (0..300)
            .map(|i| ink[i] && !(12..18).contains(&(i % 30)))
            .collect();
        assert_eq!(
            quiet.split(vec![(10, 45)], &fronts, &at, &bare, g, frames),
            vec![(10, 21), (34, 45)]
        );
    }

    #[test]
    fn a_passing_hand_does_not_move_a_cells_arrival() {
        // One ink cell: light for 0..20, with a shadow over it at 8..12, then ink from 20 on,
        // with a hand lighter than ink over it at 25..28.
        let g = grid(2, 1);
        let ink = mask(g, |x, _| x == 0);
        let sheet = mask(g, |_, _| true);
        let mut a = Arrival::new(g, &sure(&ink), &sheet, ArrivalParams::default());
        for t in 0..40 {
            let dark = (8..12).contains(&t) || (t >= 20 && !(25..28).contains(&t));
            a.push_cells(&[if dark { 60 } else { 200 }, 200], &[200, 200]);
        }
        assert_eq!(a.at[0], 20);
    }

    #[test]
    fn a_handle_over_the_path_ahead_is_not_the_ink_seen() {
        // A stroke along row 2: cell x gets its ink (50, a 0.75 darkening) at frame 20 + x.
        // From 12 frames before that, the brush's handle (170, 0.15) lies over it.
        let run = |seen_share: f32| {
            let params = ArrivalParams {
                seen_share,
                ..ArrivalParams::default()
            };
            let grey = |x: usize, y: usize, t: u32| {
                let inks = 20 + x as u32;
                match (y, t) {
                    (2, t) if t >= inks => 50,
                    (2, t) if t + 12 >= inks => 170,
                    _ => 200,
                }
            };
            row_intervals(&params, 80, grey, |_| 200)
        };
        // Frames count from 1 in the method: cell x's ink is first read in its frame 21 + x.
        for (x, (&(since, end), &(_, first_dark))) in run(0.5).iter().zip(&run(0.0)).enumerate() {
            assert_eq!(end, 21 + x as u64, "cell {x}: seen when its ink came");
            assert_eq!(
                first_dark,
                9 + x as u64,
                "cell {x}: read dark under the handle"
            );
            assert!(
                since <= 9 + x as u64,
                "cell {x}: last seen bare before the handle"
            );
        }
    }

    #[test]
    fn a_shade_ahead_of_the_brush_over_pale_ink_is_not_the_ink_seen() {
        // A stroke of pale ink along row 2: cell x gets it (170 on paper of 200, a 0.15
        // darkening) at frame 20 + x, under the brush's tip (20) for that frame and the one
        // before. From 12 frames before, the hand's shade (140, 0.3) lies over the cell: darker
        // than the ink, so by level alone it reads as the ink seen.
        let run = |seen_tip_s: f64| {
            let params = ArrivalParams {
                seen_tip_s,
                ..ArrivalParams::default()
            };
            let grey = |x: usize, y: usize, t: u32| {
                let inks = 20 + x as u32;
                match (y, t) {
                    (2, t) if t > inks => 170,
                    (2, t) if t + 1 >= inks => 20,
                    (2, t) if t + 12 >= inks => 140,
                    _ => 200,
                }
            };
            row_intervals(&params, 80, grey, |_| 200)
        };
        // Frames count from 1 in the method: cell x's tip is read in its frames 20 + x and
        // 21 + x, and its ink alone from 22 + x.
        for (x, (&(since, end), &(_, shade))) in run(1.0).iter().zip(&run(0.0)).enumerate() {
            assert!(
                (20 + x as u64..=22 + x as u64).contains(&end),
                "cell {x}: seen at the tip or after it, not at {end}"
            );
            assert_eq!(shade, 9 + x as u64, "cell {x}: read as ink under the shade");
            assert!(
                since <= 9 + x as u64,
                "cell {x}: last seen bare before the shade"
            );
        }
    }

    #[test]
    fn ink_under_a_shade_until_the_brushs_tip_arrives_at_the_tip() {
        // Row 2: a sleeve's shade (150 on paper of 200, a 0.25 darkening) lies over cell x from
        // frame 10 + x, ten frames before the brush's tip (10) passes at 20 + x and leaves its
        // ink (60, 0.7). The shade is dark, so the step fit dates the ink at it; it is lighter
        // than half the ink's darkening, so no reading sees the ink before the tip.
        let arrivals = |tip_arrival_s: f64| {
            let params = ArrivalParams {
                tip_arrival_s,
                ..ArrivalParams::default()
            };
            let grey = |x: usize, y: usize, t: u32| {
                let tip = 20 + x as u32;
                match (y, t) {
                    (2, t) if t > tip => 60,
                    (2, t) if t == tip => 10,
                    (2, t) if t + 10 >= tip => 150,
                    _ => 200,
                }
            };
            row_outcome(&params, 80, grey, |_| 200).arrival[2 * 16..3 * 16]
                .iter()
                .map(|t| t.expect("the row's cells are timed"))
                .collect::<Vec<u64>>()
        };
        // Frames count from 1 in the method: cell x's last bare reading is its frame 10 + x,
        // the tip's 21 + x, and an arrival is dated at the last reading before the ink.
        for (x, (&on, &off)) in arrivals(0.8).iter().zip(&arrivals(0.0)).enumerate() {
            let x = x as u64;
            assert_eq!(on, 20 + x, "cell {x}: arrives with the tip");
            assert_eq!(off, 10 + x, "cell {x}: without it, dated at the shade");
        }
    }

    #[test]
    fn paper_seen_bare_long_after_a_dark_spell_was_not_inked_in_it() {
        // Row 2: a dark sleeve (100 on paper of 200) lies over the cells from frame 10 to 54,
        // where no bare paper shows it; their paper is then seen bare for 40 frames, and the
        // ink (60) lands at frame 95. The spell is longer than the bare run after it, so a
        // step fit alone dates the ink at the sleeve.
        let row = |rebare_readings: u32| {
            let params = ArrivalParams {
                rebare_readings,
                ..ArrivalParams::default()
            };
            let grey = |_: usize, y: usize, t: u32| match (y, t) {
                (2, 95..) => 60,
                (2, 10..55) => 100,
                _ => 200,
            };
            row_intervals(&params, 160, grey, |_| 200)
        };
        // Frames count from 1 in the method: the last bare reading is frame 95, the ink 96.
        for (x, (&(since, seen), &(old_since, _))) in row(20).iter().zip(&row(0)).enumerate() {
            assert_eq!((since, seen), (95, 96), "cell {x}: inked when the ink came");
            assert!(old_since <= 10, "cell {x}: without it, dated at the sleeve");
        }
    }

    #[test]
    fn pale_ink_in_an_overexposed_frame_is_not_bare_paper_seen() {
        // Row 2's cell x gets a pale ink at frame 20 + x, which the over-exposed camera shows
        // at 185 on paper of 200: lighter than the dark test (176) but darker than the paper.
        // At frame 60 the exposure falls and the ink reads 120.
        let row = |bare_share: f32| {
            let params = ArrivalParams {
                bare_share,
                ..ArrivalParams::default()
            };
            let grey = |x: usize, y: usize, t: u32| match (y, t) {
                (2, t) if t >= 60 => 120,
                (2, t) if t >= 20 + x as u32 => 185,
                _ => 200,
            };
            row_intervals(&params, 100, grey, |_| 200)
        };
        // Frames count from 1 in the method: cell x's last bare frame is its frame 20 + x.
        for (x, &(since, seen)) in row(0.0).iter().enumerate() {
            assert_eq!(
                since,
                20 + x as u64,
                "cell {x}: last seen bare before its ink"
            );
            assert_eq!(seen, 61, "cell {x}: first seen dark when the exposure fell");
        }
        // Counting every reading lighter than the dark test as bare paper, the interval
        // starts after the ink came.
        for (x, &(since, _)) in row(1.0).iter().enumerate() {
            assert_eq!(since, 60, "cell {x}: the pale ink read as paper");
        }
    }

    #[test]
    fn a_clipped_reading_is_not_paper_seen_bare() {
        // Paper at 230 until frame 20, when the exposure rises and clips paper and row 2's ink
        // (which cell x gets at frame 20 + x) alike to 255; at frame 60 it falls back, and the
        // ink reads 120.
        let paper = |t: u32| if (20..60).contains(&t) { 255 } else { 230 };
        let run = |clipped_grey: u16| {
            let params = ArrivalParams {
                clipped_grey,
                ..ArrivalParams::default()
            };
            let grey = |_: usize, y: usize, t: u32| if y == 2 && t >= 60 { 120 } else { paper(t) };
            row_intervals(&params, 100, grey, paper)
        };
        // Frames count from 1 in the method: the last unclipped bare frame is frame 20.
        for (x, &(since, seen)) in run(250).iter().enumerate() {
            assert_eq!(
                (since, seen),
                (20, 61),
                "cell {x}: from the last paper seen"
            );
        }
        for (x, &(since, _)) in run(256).iter().enumerate() {
            assert_eq!(since, 60, "cell {x}: the clipped ink read as paper");
        }
    }

    #[test]
    fn two_strokes_far_apart_in_time_are_two_elements() {
        let g = grid(20, 6);
        let ink = mask(g, |x, y| y == 2 && x != 10);
        let sheet = mask(g, |_, _| true);
        let mut a = Arrival::new(
            g,
            &sure(&ink),
            &sheet,
            ArrivalParams {
                min_burst_cells: 1,
                ..ArrivalParams::default()
            },
        );
        // Left half painted over frames 10..14, right half over 60..64 (30 fps: 1.5 s apart).
        paint(&mut a, g, 100, |x, y, t| {
            let arrives = if x < 10 {
                10 + x as u32 / 2
            } else {
                60 + (x as u32 - 10) / 2
            };
            y == 2 && x != 10 && t >= arrives
        });
        let out = a.finish_stream(&Clock::constant(30.0));
        assert_eq!(out.elements.len(), 2);
        assert!(out.elements[0].first_frame < out.elements[1].first_frame);
        assert_eq!(out.elements[0].mask.count(), 10);
        assert!(out.elements[1].keyframe >= 64);
    }

    #[test]
    fn older_ink_darkened_near_an_element_is_its_but_a_rim_far_away_is_not() {
        // The element along row 2 (x 0..=9); darkened older ink: a piece from x 12 to 25
        // (3 cells away at its nearest, reaching far beyond) and a rim at x 35..=38 (25 away).
        let g = grid(40, 5);
        let element = mask(g, |x, y| y == 2 && x < 10);
        let darkened = mask(g, |x, y| {
            y == 2 && ((12..=25).contains(&x) || (35..=38).contains(&x))
        });
        let mut got = pieces_near(&darkened, &element, 4);
        got.sort_unstable();
        let want: Vec<usize> = (12..=25).map(|x| 2 * 40 + x).collect();
        assert_eq!(got, want);
        assert_eq!(pieces_near(&darkened, &element, 30).len(), 18);
    }

    #[test]
    fn a_rim_of_older_ink_cut_off_from_a_later_stroke_goes_back_to_the_older_ink() {
        // Older ink (burst 0, from frame 10): rows 2..=4, x 0..=9. A later stroke (burst 1,
        // from frame 40) runs down column 11, with a cell at (10, 3) touching it. Burst 1 also
        // holds two cells cut off from it on the older ink's edge, (5, 1) and (7, 5), and one
        // inside the older ink, (3, 3), where the later stroke might have crossed it.
        let g = grid(13, 7);
        let ink = |x: usize, y: usize| {
            ((2..=4).contains(&y) && x <= 10) || x == 11 || (x, y) == (5, 1) || (x, y) == (7, 5)
        };
        let is_ink: Vec<bool> = (0..g.len()).map(|i| ink(i % 13, i / 13)).collect();
        let later =
            |x: usize, y: usize| x == 11 || [(10, 3), (5, 1), (7, 5), (3, 3)].contains(&(x, y));
        let mut label: Vec<u32> = (0..g.len())
            .map(|i| {
                let (x, y) = (i % 13, i / 13);
                match (ink(x, y), later(x, y)) {
                    (false, _) => u32::MAX,
                    (true, true) => 1,
                    (true, false) => 0,
                }
            })
            .collect();
        for (piece, from, to) in rims_to_older(&label, &[10, 40], &is_ink, g) {
            assert_eq!((from, to), (1, 0));
            for i in piece {
                label[i] = to;
            }
        }
        let at = |x: usize, y: usize| label[y * 13 + x];
        assert_eq!((at(5, 1), at(7, 5)), (0, 0), "the rims go to the older ink");
        assert_eq!(
            at(3, 3),
            1,
            "a cell inside the older ink, with no bare paper beside it, stays"
        );
        assert_eq!(at(10, 3), 1, "a cell joined to its stroke stays");
        assert!(
            (0..7).all(|y| at(11, y) == 1),
            "the later stroke stays whole"
        );
        // The older ink's own cells are never moved to a later burst.
        assert!((0..10).all(|x| at(x, 2) == 0 && at(x, 4) == 0));
    }

    #[test]
    fn ink_that_arrives_with_no_hand_near_joins_the_stroke_it_touches() {
        // A stroke along row 5 (x 2..=30) painted over frames 10..24 with the hand beside the
        // brush on the bare paper below it; then, at frame 80, with nothing near, 7 more cells
        // (x 31..=37) turn dark where the stroke's tip ends: a change of light, not a stroke.
        let g = grid(40, 16);
        let ink = mask(g, |x, y| y == 5 && (2..=37).contains(&x));
        let sheet = mask(g, |_, _| true);
        let run = |brush_share: f64| {
            let params = ArrivalParams {
                brush_share,
                ..ArrivalParams::default()
            };
            let mut a = Arrival::new(g, &sure(&ink), &sheet, params);
            paint(&mut a, g, 120, |x, y, t| {
                let brush = 2 + 2 * (t.saturating_sub(10) as usize);
                let hand = (10..24).contains(&t) && (9..=12).contains(&y);
                let painted = match x {
                    2..=30 => t >= 10 + (x as u32 - 2) / 2,
                    31..=37 => t >= 80,
                    _ => false,
                };
                (y == 5 && painted) || (hand && (brush..brush + 6).contains(&x))
            });
            a.finish_stream(&Clock::constant(30.0)).elements
        };
        let folded = run(ArrivalParams::default().brush_share);
        assert_eq!(folded.len(), 1);
        assert_eq!(folded[0].mask.count(), 36);
        assert!(folded[0].last_frame < 40, "{}", folded[0].last_frame);
        // Without the rule, the late cells are an element of their own.
        assert_eq!(run(0.0).len(), 2);
    }

    #[test]
    fn a_stroke_of_lone_cells_is_dust_and_a_signature_stroke_is_not() {
        let g = grid(20, 10);
        // 12 cells, no two beside each other: 1 cell a piece.
        let dust = mask(g, |x, y| y % 3 == 0 && x % 4 == 0);
        assert_eq!(dust.side_components().len(), dust.count());
        // A small stroke of 2 by 6 cells: one piece of 12.
        let stroke = mask(g, |x, y| (4..=5).contains(&y) && (3..=8).contains(&x));
        assert_eq!(stroke.side_components().len(), 1);
        let p = ArrivalParams::default().dust_piece_cells;
        assert!((dust.count() as f64) < p * dust.side_components().len() as f64);
        assert!((stroke.count() as f64) >= p * stroke.side_components().len() as f64);
    }

    /// A stroke down column x 10..=14 from `from` to `to` (rows), painted at frames
    /// `first..=last`, on a 30 × 100 grid.
    fn column_stroke(from: usize, to: usize, (first, last): (u64, u64)) -> Stroke {
        let (top, bottom) = (from.min(to), from.max(to));
        Stroke {
            mask: mask(grid(30, 100), |x, y| {
                (10..=14).contains(&x) && (top..=bottom).contains(&y)
            }),
            first,
            last,
            latest: last,
            start: (12.0, from as f64),
            end: (12.0, to as f64),
            half_width: 2.5,
        }
    }

    #[test]
    fn a_stroke_left_mostly_as_rims_of_older_ink_joins_the_stroke_it_touches() {
        // An older leaf down column 10..=14, rows 20..=90, and beside it a later burst of 8
        // cells (column 15, rows 50..=57). 30 more of that burst's cells went to the leaf as
        // its rims: what is left is no stroke and joins the leaf. Had only 5 gone, the burst
        // was mostly its own ink (a leaf painted mostly over the older one) and stays.
        let leaf = column_stroke(90, 20, (0, 20));
        let rest = Stroke {
            mask: mask(grid(30, 100), |x, y| x == 15 && (50..=57).contains(&y)),
            ..column_stroke(57, 50, (60, 64))
        };
        let fold = |rims: usize| -> Vec<usize> {
            let mut strokes = vec![leaf.clone(), rest.clone()];
            fold_rimmed(&mut strokes, &[0, rims], 20);
            strokes.iter().map(|s| s.mask.count()).collect()
        };
        let whole = leaf.mask.count();
        assert_eq!(fold(30), [whole + 8, 0], "the rims' burst joins the leaf");
        assert_eq!(fold(5), [whole, 8], "a burst mostly of its own ink stays");
    }

    #[test]
    fn a_second_stroke_whose_first_cells_went_into_the_first_still_continues_it() {
        // A leaf from its base (row 90) up to its turn (row 30), then on to its tip. Under the
        // arm the second stroke's first cells (rows 21-29) went into the first, whose end is
        // now at row 40, and the second starts at row 20: 20 cells on, past the reach of 3
        // widths (15), but a third of its way from the first's start. A stroke from the base
        // is a new leaf.
        let first = Stroke {
            end: (12.0, 40.0),
            ..column_stroke(90, 21, (0, 20))
        };
        let next = column_stroke(20, 0, (24, 40));
        let from_base = column_stroke(88, 60, (24, 40));
        let clock = Clock::constant(30.0);
        let groups = |p: &ArrivalParams, second: &Stroke| -> Vec<usize> {
            group(&[first.clone(), second.clone()], &[1.0], p, &clock)
                .iter()
                .map(|g| g.strokes.len())
                .collect()
        };
        let params = ArrivalParams::default();
        assert_eq!(
            groups(&params, &next),
            [2],
            "the leaf's two strokes are one element"
        );
        assert_eq!(
            groups(&params, &from_base),
            [1, 1],
            "the next leaf is its own"
        );
        let reach_only = ArrivalParams {
            merge_end_ratio: 0.0,
            ..params
        };
        assert_eq!(
            groups(&reach_only, &next),
            [1, 1],
            "by reach alone the leaf splits"
        );
    }

    #[test]
    fn the_keyframe_comes_after_the_tips_last_cell_not_the_strokes_tail_quantile() {
        // A 60-cell stroke painted two cells a frame over frames 10..38 whose last two cells,
        // the tapering tip, arrive one at a time at frames 45 and 47 (too few for a burst);
        // another element at frame 100 (30 fps).
        let g = grid(64, 3);
        let ink = mask(g, |x, y| y == 1 && x != 60);
        let sheet = mask(g, |_, _| true);
        let mut a = Arrival::new(g, &sure(&ink), &sheet, ArrivalParams::default());
        let arrives = |x: usize| match x {
            0..=57 => 10 + x as u32 / 2,
            58 => 45,
            59 => 47,
            _ => 100,
        };
        paint(&mut a, g, 160, |x, y, t| {
            ink.data[y * g.width + x] != 0 && t >= arrives(x)
        });
        let out = a.finish_stream(&Clock::constant(30.0));
        assert_eq!(out.elements.len(), 2);
        // The tail quantile ends the stroke before its tip…
        assert!(
            out.elements[0].last_frame < 47,
            "{}",
            out.elements[0].last_frame
        );
        // …but the element is complete only once the tip is there.
        assert!(
            (48..100).contains(&out.elements[0].keyframe),
            "keyframe {}",
            out.elements[0].keyframe
        );
    }

    /// A one-stroke element of `mask`, painted at frame 0.
    fn element(mask: GridMask) -> GridElement {
        GridElement {
            mask,
            keyframe: 0,
            strokes: 1,
            first_frame: 0,
            last_frame: 0,
            parts: Vec::new(),
        }
    }

    /// Two leaves on a 30-cell-wide sheet that is all paper, painted left to right from frames
    /// 10 (A) and 100 (B), half a column a frame, over 200 frames on paper of 200: cell `i`
    /// reads `grey(i, A there yet, B there yet)`.
    fn two_leaves(
        g: Grid,
        ink: &GridMask,
        params: &ArrivalParams,
        grey: impl Fn(usize, bool, bool) -> u8,
    ) -> Outcome {
        let params = ArrivalParams {
            min_burst_cells: 1,
            min_stroke_fraction: 0.05,
            ..*params
        };
        let sheet = mask(g, |_, _| true);
        let mut a = Arrival::new(g, &sure(ink), &sheet, params);
        for t in 0..200u32 {
            let row: Vec<u8> = (0..g.len())
                .map(|i| {
                    let x = (i % g.width) as u32;
                    grey(i, t >= 10 + x / 2, t >= 100 + x / 2)
                })
                .collect();
            a.push_cells(&row, &vec![200; g.len()]);
        }
        a.finish_stream(&Clock::constant(30.0))
    }

    #[test]
    fn a_leaf_painted_over_an_older_one_holds_the_ink_it_darkened() {
        // Leaf A (rows 2..=6, x 2..=25) painted over frames 10..22; a second later, leaf B lies
        // on A (rows 3..=6, x 4..=22: 76 cells) with 3 cells of its own below (row 7), too few
        // for a stroke: over A it is only A's ink darkening again (60 → 20 of 200).
        let g = grid(30, 10);
        let a_ink = mask(g, |x, y| (2..=6).contains(&y) && (2..=25).contains(&x));
        let b_over = mask(g, |x, y| (3..=6).contains(&y) && (4..=22).contains(&x));
        let b_own = mask(g, |x, y| y == 7 && (10..=12).contains(&x));
        let mut ink = a_ink.clone();
        ink.union_with(&b_own);
        let run = |redarken_min_cells: usize| {
            let params = ArrivalParams {
                redarken_min_cells,
                ..ArrivalParams::default()
            };
            two_leaves(g, &ink, &params, |i, a_on, b_on| {
                let over = b_over.is_set(i) && b_on;
                match (a_ink.is_set(i) && a_on, over || (b_own.is_set(i) && b_on)) {
                    (true, true) => 20,
                    (true, false) | (false, true) => 60,
                    (false, false) => 200,
                }
            })
        };
        // Without the rule B is hidden in A.
        assert_eq!(run(0).elements.len(), 1);
        let out = run(10);
        assert_eq!(out.elements.len(), 2, "B is found");
        let (a, b) = (&out.elements[0], &out.elements[1]);
        assert!(a.first_frame < 30 && b.first_frame >= 100, "{a:?} {b:?}");
        // B holds the overlap and its own ink; A keeps all of its own, overlap included.
        assert_eq!(b.mask.intersection(&b_over).count(), b_over.count());
        assert_eq!(b.mask.intersection(&b_own).count(), b_own.count());
        assert_eq!(a.mask.intersection(&a_ink).count(), a_ink.count());
        assert_eq!(a.mask.intersection(&b_own).count(), 0);
    }

    /// 200 frames of leaf A (rows 2..=6, x 2..=25 of a 30 × 10 sheet, all ink in the scan),
    /// each cell inked (40 of 200) from frame 10 + x / 2, reading `sleeve(cell, frame, came)`
    /// as (grey, paper light) where that gives one.
    fn a_leaf_under_a_sleeve(
        params: &ArrivalParams,
        sleeve: impl Fn(usize, u32, u32) -> Option<(u8, u8)>,
    ) -> Outcome {
        let g = grid(30, 10);
        let ink = mask(g, |x, y| (2..=6).contains(&y) && (2..=25).contains(&x));
        let sheet = mask(g, |_, _| true);
        let mut a = Arrival::new(g, &sure(&ink), &sheet, *params);
        for t in 0..200u32 {
            let (mut grey, mut paper) = (vec![200u8; g.len()], vec![200u8; g.len()]);
            for i in ink.cells() {
                let came = 10 + (i % g.width) as u32 / 2;
                if let Some(reading) = sleeve(i, t, came) {
                    (grey[i], paper[i]) = reading;
                } else if t >= came {
                    grey[i] = 40;
                }
            }
            a.push_cells(&grey, &paper);
        }
        a.finish_stream(&Clock::constant(30.0))
    }

    #[test]
    fn ink_darkening_again_as_a_light_sleeve_lifts_off_it_is_no_leaf_painted_over_it() {
        // Leaf A (120 cells) covered by a light sleeve two frames after each cell came, until
        // frame 100: there it reads 150 in a light of 185 (0.925 of the paper's 200), lighter
        // than the ink. When the sleeve lifts, the ink reads 40 again, darker than it did
        // under the sleeve.
        let run = |log_shade_ratio: f32| {
            let params = ArrivalParams {
                log_shade_ratio,
                ..ArrivalParams::default()
            };
            a_leaf_under_a_sleeve(&params, |_, t, came| {
                (t >= came + 2 && t < 100).then_some((150, 185))
            })
            .elements
        };
        let found = run(ArrivalParams::default().log_shade_ratio);
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!(found[0].mask.count(), 120);
        // Read in the sleeve's light, the lift is a second darkening: an element of its own.
        assert_eq!(run(0.0).len(), 2);
    }

    #[test]
    fn fresh_ink_under_a_light_sleeve_that_reads_as_paper_goes_back_to_its_stroke() {
        // Leaf A (120 cells) painted over frames 11..22. A light sleeve lies over its first
        // half (x < 14) two frames after each cell came, until frame 80: there it reads as
        // paper (185 in a light of 185, 0.925 of the paper's 200). When it lifts, the ink it
        // hid reads 40.
        let under = |i: usize| i % 30 < 14;
        let run = |lit_shade_ratio: f32| {
            let params = ArrivalParams {
                lit_shade_ratio,
                ..ArrivalParams::default()
            };
            a_leaf_under_a_sleeve(&params, |i, t, came| {
                (under(i) && t >= came + 2 && t < 80).then_some((185, 185))
            })
        };
        let out = run(ArrivalParams::default().lit_shade_ratio);
        assert_eq!(out.elements.len(), 1, "{:?}", out.elements);
        assert_eq!(out.elements[0].mask.count(), 120);
        // Each hidden cell's interval starts before its ink came (frame 10 + x / 2, + 1 as
        // pushed), for the sleeve's light said nothing of its paper.
        let hidden: Vec<usize> = out.elements[0].mask.cells().filter(|&i| under(i)).collect();
        assert_eq!(hidden.len(), 60);
        for i in hidden {
            let (since, _) = out.intervals[i].expect("timed");
            assert!(since <= 11 + (i % 30) as u64 / 2, "{i}: {since}");
        }
        // Read as paper seen bare, the sleeve's frames start the interval after the ink came,
        // and the ink it hid is a stroke of its own when it lifts.
        let out = run(0.0);
        assert_eq!(out.elements.len(), 2, "{:?}", out.elements);
    }

    #[test]
    fn older_ink_unseen_through_a_quiet_window_is_still_seen_darkened_by_a_later_leaf() {
        // Leaf A (rows 2..=6, x 2..=15) is painted from frame 10, leaf B (rows 9..=10) from
        // 100, leaf C (rows 2..=6, x 12..=30) from 200, over A's last four columns (20 cells:
        // 40 → 15 of 200). The camera does not see A from B's painting until C's (105..205), so
        // the level C's window is held against is the one A's own window saw.
        let g = grid(34, 13);
        let a_ink = mask(g, |x, y| (2..=6).contains(&y) && (2..=15).contains(&x));
        let b_ink = mask(g, |x, y| (9..=10).contains(&y) && (2..=30).contains(&x));
        let c_ink = mask(g, |x, y| (2..=6).contains(&y) && (12..=30).contains(&x));
        let over = a_ink.intersection(&c_ink);
        let ink = a_ink.union(&b_ink).union(&c_ink);
        let sheet = mask(g, |_, _| true);
        let mut a = Arrival::new(g, &sure(&ink), &sheet, ArrivalParams::default());
        for t in 0..300u32 {
            let (mut grey, mut paper) = (vec![200u8; g.len()], vec![200u8; g.len()]);
            for i in ink.cells() {
                let x = (i % g.width) as u32;
                let on = |leaf: &GridMask, from: u32| leaf.is_set(i) && t >= from;
                if a_ink.is_set(i) && (105..205).contains(&t) {
                    (grey[i], paper[i]) = (0, 0);
                } else if on(&a_ink, 10 + x / 2) && on(&c_ink, 200 + x.saturating_sub(12) / 2) {
                    grey[i] = 15;
                } else if on(&a_ink, 10 + x / 2)
                    || on(&b_ink, 100 + x / 2)
                    || on(&c_ink, 200 + x.saturating_sub(12) / 2)
                {
                    grey[i] = 40;
                }
            }
            a.push_cells(&grey, &paper);
        }
        let els = a.finish_stream(&Clock::constant(30.0)).elements;
        assert_eq!(els.len(), 3, "A, B and C: {els:?}");
        assert!(els[2].first_frame >= 200, "{:?}", els[2]);
        assert_eq!(els[2].mask.intersection(&over).count(), over.count());
    }

    #[test]
    fn older_ink_under_a_light_sleeve_through_a_quiet_window_is_not_painted_over_after_it() {
        // Leaf A (rows 2..=6, x 2..=15) is painted from frame 10, leaf B (rows 9..=10) from
        // 100, leaf C (rows 2..=6, x 16..=30, beside A) from 200. A light sleeve
        // lies over A through B's quiet window (frames 110..190): A reads 150 in a light of 185
        // (0.925 of the paper's 200), lighter than its ink (40). After it, A reads 40 again,
        // which is darker than B's window saw it, but C was not painted over it.
        let g = grid(34, 13);
        let a_ink = mask(g, |x, y| (2..=6).contains(&y) && (2..=15).contains(&x));
        let b_ink = mask(g, |x, y| (9..=10).contains(&y) && (2..=30).contains(&x));
        let c_ink = mask(g, |x, y| (2..=6).contains(&y) && (16..=30).contains(&x));
        let ink = a_ink.union(&b_ink).union(&c_ink);
        let sheet = mask(g, |_, _| true);
        let run = |quiet_faint_share: f32, sleeve: bool| {
            let params = ArrivalParams {
                quiet_faint_share,
                ..ArrivalParams::default()
            };
            let mut a = Arrival::new(g, &sure(&ink), &sheet, params);
            for t in 0..300u32 {
                let (mut grey, mut paper) = (vec![200u8; g.len()], vec![200u8; g.len()]);
                for i in ink.cells() {
                    let x = (i % g.width) as u32;
                    let came = if a_ink.is_set(i) {
                        10 + x / 2
                    } else if b_ink.is_set(i) {
                        100 + x / 2
                    } else {
                        200 + (x - 16) / 2
                    };
                    if sleeve && a_ink.is_set(i) && (110..190).contains(&t) {
                        (grey[i], paper[i]) = (150, 185);
                    } else if t >= came {
                        grey[i] = 40;
                    }
                }
                a.push_cells(&grey, &paper);
            }
            a.finish_stream(&Clock::constant(30.0)).elements
        };
        let c_holds_of_a = |els: &[GridElement]| {
            assert_eq!(els.len(), 3, "A, B and C: {els:?}");
            assert!(els[2].first_frame >= 200, "{:?}", els[2]);
            els[2].mask.intersection(&a_ink).count()
        };
        // C holds A's edge beside it, as it does with no sleeve…
        let share = ArrivalParams::default().quiet_faint_share;
        let edge = c_holds_of_a(&run(share, false));
        assert_eq!(edge, 5, "its column x 15");
        assert_eq!(c_holds_of_a(&run(share, true)), edge);
        // …but read in the sleeve's light, A looked paler in B's window: C took five of its
        // columns.
        assert_eq!(c_holds_of_a(&run(0.0, true)), 5 * edge);
    }

    #[test]
    fn a_base_laid_over_two_older_layers_holds_the_third_layer_it_darkened_a_little() {
        // Older ink A (rows 2..=6, x 2..=12), already two layers deep, reads 12 of 200 from
        // frame 10 on. A later leaf B (rows 2..=6, x 10..=25) is painted from frame 100; where
        // it lies on A (x 10..=12, 15 cells) the third layer reads 7: 6 levels darker on the
        // paper-relative scale, at 0.58 of its brightness.
        let g = grid(30, 10);
        let a_ink = mask(g, |x, y| (2..=6).contains(&y) && (2..=12).contains(&x));
        let b_ink = mask(g, |x, y| (2..=6).contains(&y) && (10..=25).contains(&x));
        let ink = a_ink.union(&b_ink);
        let over = a_ink.intersection(&b_ink);
        let run = |darken_levels: f32| {
            let params = ArrivalParams {
                darken_levels,
                ..ArrivalParams::default()
            };
            let reading = |i, a_on, b_on| match (a_ink.is_set(i) && a_on, b_ink.is_set(i) && b_on) {
                (true, true) => 7,
                (true, false) => 12,
                (false, true) => 60,
                (false, false) => 200,
            };
            two_leaves(g, &ink, &params, reading).elements
        };
        let held = |els: &[GridElement]| {
            assert_eq!(els.len(), 2, "A and B");
            assert!(els[1].first_frame >= 100, "{:?}", els[1]);
            els[1].mask.intersection(&over).count()
        };
        assert_eq!(
            held(&run(ArrivalParams::default().darken_levels)),
            over.count()
        );
        // At 8 levels B held only the column beside its own, the edge the two share.
        assert_eq!(held(&run(8.0)), 5);
    }

    #[test]
    fn a_crossing_gap_is_closed_but_a_side_by_side_neighbour_is_not() {
        let g = grid(21, 21);
        // New stroke: horizontal band y 9..=11, cut at x 9..=11 by an older vertical band.
        let older = mask(g, |x, _| (9..=11).contains(&x));
        let new = mask(g, |x, y| (9..=11).contains(&y) && !(9..=11).contains(&x));
        let gaps = crossing_gaps(&new, &older, 24);
        let want: Vec<usize> = (9..=11)
            .flat_map(|y| (9..=11).map(move |x| y * 21 + x))
            .collect();
        assert_eq!(gaps, want);
    }

    #[test]
    fn a_stroke_cut_in_pieces_by_a_wide_stem_is_closed_across_it_but_one_laid_along_is_not() {
        let g = grid(40, 30);
        let run = |older: &GridMask, later: &GridMask, angle: f64| -> Vec<usize> {
            let mut els = vec![element(older.clone()), element(later.clone())];
            let p = ArrivalParams {
                crossing_angle: angle,
                ..ArrivalParams::default()
            };
            fill_crossing_pieces(&mut els, &p);
            (0..g.len())
                .filter(|&i| els[1].mask.data[i] != later.data[i])
                .collect()
        };
        // An older stem at x 15..=24. A later stroke starts just before it (6 cells at x
        // 12..=14, rows 20..=21) and goes on beyond it, rising (x 25..=35, rows 14..=18).
        let stem = mask(g, |x, _| (15..=24).contains(&x));
        let crossing = mask(g, |x, y| {
            ((12..=14).contains(&x) && (20..=21).contains(&y))
                || ((25..=35).contains(&x) && (14..=18).contains(&y))
        });
        let closed = run(&stem, &crossing, 40.0);
        assert!(
            closed.iter().all(|&i| stem.is_set(i)),
            "only the stem's ink is closed"
        );
        for (x, y) in [(15, 20), (20, 18), (24, 15)] {
            assert!(closed.contains(&(y * 40 + x)), "({x}, {y}) is the crossing");
        }
        assert!(
            !closed.contains(&(10 * 40 + 20)),
            "far above the stroke is not"
        );
        // A later leaf laid along the stem (x 25..=28), cut where the stem's edge bulges into
        // it (x 25..=26, rows 11..=15): the lines between its pieces run along the stem.
        let bulging = stem.union(&mask(g, |x, y| {
            (25..=26).contains(&x) && (11..=15).contains(&y)
        }));
        let along = mask(g, |x, y| {
            (25..=28).contains(&x) && ((2..=10).contains(&y) || (16..=26).contains(&y))
        });
        assert_eq!(run(&bulging, &along, 40.0), Vec::<usize>::new());
        assert!(
            !run(&bulging, &along, 0.0).is_empty(),
            "without the angle test, the bulge would be closed"
        );
    }

    #[test]
    fn touching_elements_each_hold_a_quarter_of_the_others_cell_beside_their_own() {
        use opencv::core::Mat;
        use opencv::prelude::*;
        let g = grid(12, 3);
        // Older ink at x 0..=5, the later stroke at x 6..=8 on row 1 only.
        let older = mask(g, |x, _| x <= 5);
        let later = mask(g, |x, y| (6..=8).contains(&x) && y == 1);
        let mut els = vec![element(older.clone()), element(later.clone())];
        share_edges(&mut els, 0.0);
        assert_eq!(els[1].mask, later, "0 shares nothing");
        share_edges(&mut els, 0.25);
        let w = els[1].mask.data[12 + 5];
        // The older element holds the later one's first cell on row 1, at the same weight.
        let took: Vec<(usize, u8)> = (0..36)
            .filter(|&i| els[0].mask.data[i] != older.data[i])
            .map(|i| (i, els[0].mask.data[i]))
            .collect();
        assert_eq!(
            took,
            vec![(12 + 6, w)],
            "the older element takes the cell beside its own"
        );
        assert!(
            w > 0 && w < 128,
            "the side-by-side cell is shared, weighted {w}"
        );
        let shared: Vec<usize> = (0..36)
            .filter(|&i| els[1].mask.data[i] != 0 && later.data[i] == 0)
            .collect();
        assert_eq!(shared, vec![12 + 5], "only the cell beside its own");
        // Inflated as the scan projection does, 8 px a cell: a quarter of the shared cell is
        // each element's, from its own side.
        let on = |m: &GridMask, cell: usize| {
            let row: Vec<u8> = (0..12).map(|x| m.data[12 + x]).collect();
            let small = Mat::new_rows_cols_with_data(1, 12, &row).unwrap();
            let mut big = Mat::default();
            opencv::imgproc::resize(
                &small,
                &mut big,
                opencv::core::Size::new(96, 1),
                0.0,
                0.0,
                opencv::imgproc::INTER_LINEAR,
            )
            .unwrap();
            let px = big.data_bytes().unwrap()[cell * 8..cell * 8 + 8].to_vec();
            px.iter().map(|v| u8::from(*v >= 128)).collect::<Vec<u8>>()
        };
        assert_eq!(
            on(&els[1].mask, 5),
            [0, 0, 0, 0, 0, 0, 1, 1],
            "the later's side of cell 5"
        );
        assert_eq!(
            on(&els[0].mask, 6),
            [1, 1, 0, 0, 0, 0, 0, 0],
            "the older's side of cell 6"
        );
    }
}
