//! Drawing a [`Review`] into a ratatui buffer: title, warnings, the large picture with
//! overlays, the element list, the small pictures (or the registration magnifier), the
//! timeline, the status line with the mode's keys, and the help overlay. Views read the state
//! and never change it; [`areas`] is the one layout, shared with [`hit`] for the mouse.

mod panes;
pub mod picture;
mod timeline;

use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Clear, Paragraph, Widget, Wrap};

use super::derive::ElementState;
use super::keymap::Table;
use super::{Action, MIN_SIZE, Mode, Review};
use crate::scene::Point;

pub use panes::Pane;

/// Where everything goes on a screen of a given size.
#[derive(Clone, Copy, Debug, Default)]
pub struct Areas {
    pub title: Rect,
    /// The warnings line (empty when there are none).
    pub banner: Rect,
    pub big: Rect,
    pub list: Rect,
    /// Three small pictures, or (registration) nothing: `magnifier` has their place.
    pub small: [Rect; 3],
    pub magnifier: Rect,
    /// Text about the selected element, with `--no-images`.
    pub details: Rect,
    pub time: Rect,
    pub status: Rect,
}

/// How many timeline rows `--no-images` gives to painting spans (one per element).
const SPAN_ROWS: usize = 8;

/// The layout of `r` in `area`.
#[must_use]
pub fn areas(r: &Review, area: Rect) -> Areas {
    let warn = u16::from(!r.session.proposal.warnings.is_empty());
    let status_rows = status_lines(r, area.width).len() as u16;
    let spans = if r.display.images {
        0
    } else {
        // Painting spans get what the list can spare, keeping it 8 rows.
        let spare = usize::from(area.height.saturating_sub(1 + warn + 5 + status_rows + 8));
        r.derived.elements.len().min(SPAN_ROWS).min(spare) as u16
    };
    let [title, banner, middle, time, status] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(warn),
        Constraint::Min(8),
        Constraint::Length(5 + spans),
        Constraint::Length(status_rows),
    ])
    .areas(area);
    let mut a = Areas {
        title,
        banner,
        time,
        status,
        ..Areas::default()
    };
    if !r.display.images {
        let [list, details] =
            Layout::horizontal([Constraint::Percentage(62), Constraint::Percentage(38)])
                .areas(middle);
        a.list = list;
        a.details = details;
        return a;
    }
    // The list needs 36 columns to show every column whole.
    let side_w = (middle.width * 42 / 100).max(36).min(middle.width / 2);
    let [big, side] =
        Layout::horizontal([Constraint::Min(20), Constraint::Length(side_w)]).areas(middle);
    a.big = big;
    if matches!(r.mode, Mode::Registration(_)) {
        a.magnifier = side;
        return a;
    }
    let [list, small] =
        Layout::vertical([Constraint::Percentage(45), Constraint::Percentage(55)]).areas(side);
    a.list = list;
    a.small = Layout::horizontal([Constraint::Ratio(1, 3); 3]).areas(small);
    a
}

impl Widget for &Review {
    fn render(self, area: Rect, buf: &mut Buffer) {
        if area.width < MIN_SIZE.0 || area.height < MIN_SIZE.1 {
            too_small(area, buf);
            return;
        }
        let a = areas(self, area);
        self.title(a.title, buf);
        self.banner(a.banner, buf);
        if self.display.images {
            panes::big(self, a.big, buf);
        }
        if a.list.height > 0 {
            self.list(a.list, buf);
        }
        for (pane, rect) in [Pane::Paper, Pane::Scan, Pane::Element]
            .into_iter()
            .zip(a.small)
        {
            if rect.height > 0 {
                panes::small(self, pane, rect, buf);
            }
        }
        if a.magnifier.height > 0 {
            panes::magnifier(self, a.magnifier, buf);
        }
        if a.details.height > 0 {
            self.details(a.details, buf);
        }
        timeline::render(self, a.time, buf);
        self.status_line(a.status, buf);
        if self.warnings {
            self.warnings_overlay(area, buf);
        }
        if self.help.is_some() {
            self.help_overlay(area, buf);
        }
    }
}

fn too_small(area: Rect, buf: &mut Buffer) {
    let msg = format!(
        "The terminal is {}×{}; sumie needs at least {}×{}. Make the window larger (or the font smaller).",
        area.width, area.height, MIN_SIZE.0, MIN_SIZE.1
    );
    Paragraph::new(msg)
        .wrap(Wrap { trim: true })
        .render(area, buf);
}

/// What a click at cell `(col, row)` lands on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Hit {
    /// A point of the large picture, in scan pixels.
    Picture(Point),
    /// A row of the element list (index into the elements).
    List(usize),
    /// A frame of the timeline.
    Timeline(u64),
    None,
}

/// What is under cell `(col, row)` of the screen as `r` draws it at `r.size`.
#[must_use]
pub fn hit(r: &Review, col: u16, row: u16) -> Hit {
    let screen = Rect::new(0, 0, r.size.0, r.size.1);
    if screen.width < MIN_SIZE.0 || screen.height < MIN_SIZE.1 {
        return Hit::None;
    }
    let a = areas(r, screen);
    let inside = |rect: Rect| rect.contains(ratatui::layout::Position::new(col, row));
    if r.display.images && inside(a.big) {
        return panes::scan_point(r, a.big, col, row).map_or(Hit::None, Hit::Picture);
    }
    if a.list.height > 0 && inside(a.list) {
        let inner = list_block().inner(a.list);
        if row > inner.y && row < inner.bottom() {
            let (first, _) = list_window(r, inner);
            return Hit::List(first + usize::from(row - inner.y - 1));
        }
        return Hit::None;
    }
    if inside(a.time) {
        return timeline::frame_at(r, a.time, col).map_or(Hit::None, Hit::Timeline);
    }
    Hit::None
}

fn list_block() -> Block<'static> {
    Block::new().borders(Borders::ALL).title(" elements ")
}

/// The first element row shown and how many fit, keeping the selected one in view.
fn list_window(r: &Review, inner: Rect) -> (usize, usize) {
    let rows = usize::from(inner.height.saturating_sub(1));
    (r.selected.saturating_sub(rows.saturating_sub(1)), rows)
}

/// The title's pieces, longest first, and the one that must always show (the counts).
fn title_text(r: &Review, width: usize) -> String {
    let count = |s| r.derived.elements.iter().filter(|e| e.state == s).count();
    let (acc, rej, todo) = (
        count(ElementState::Accepted),
        count(ElementState::Rejected),
        count(ElementState::Proposed),
    );
    let seg = r.segment().map(|s| (s + 1, r.derived.registration.len()));
    let secs = r.frame as f64 / r.fps();
    let frame = format!("frame {}/{}", r.frame, r.last_frame());
    let long = format!("{acc} accepted, {rej} rejected, {todo} to review");
    let short = format!("{acc}✓ {rej}✗ {todo} to review");
    let name = &r.name;
    let mut tries = Vec::new();
    if let Some((s, n)) = seg {
        tries.push(format!(
            " sumie · {name} · {frame} · {secs:.2} s · segment {s}/{n} · {long}"
        ));
        tries.push(format!(
            " sumie · {name} · {frame} · {secs:.1} s · seg {s}/{n} · {long}"
        ));
    }
    tries.push(format!(" sumie · {name} · {frame} · {secs:.1} s · {long}"));
    tries.push(format!(" sumie · {name} · {frame} · {long}"));
    tries.push(format!(" {name} · {frame} · {short}"));
    let fits = |t: &String| t.chars().count() <= width;
    if let Some(t) = tries.iter().find(|t| fits(t)) {
        return t.clone();
    }
    // A long folder name gives way last, cut in the middle of nowhere important.
    let rest = format!(" · {frame} · {short}");
    let room = width.saturating_sub(rest.chars().count() + 2);
    let cut: String = name.chars().take(room).collect();
    format!(" {cut}…{rest}")
}

/// What `e` does in `table`'s keys, for the hint line: "ret keeps".
fn hint(r: &Review, table: Table, action: Action, what: &str) -> String {
    format!("{} {what}", r.key_name(table, action))
}

/// Four nudges as one hint: "arrows" when they are the arrow keys.
fn arrows(r: &Review, table: Table, fine: bool) -> String {
    let acts = if fine {
        [
            Action::NudgeLeftFine,
            Action::NudgeRightFine,
            Action::NudgeUpFine,
            Action::NudgeDownFine,
        ]
    } else {
        [
            Action::NudgeLeft,
            Action::NudgeRight,
            Action::NudgeUp,
            Action::NudgeDown,
        ]
    };
    let names: Vec<String> = acts.into_iter().map(|a| r.key_name(table, a)).collect();
    let plain = ["left", "right", "up", "down"];
    if names.iter().zip(plain).all(|(n, p)| *n == p) {
        "arrows".into()
    } else if names.iter().zip(plain).all(|(n, p)| *n == format!("S-{p}")) {
        "S-arrows".into()
    } else {
        names.join("/")
    }
}

/// The keys of the current mode, most needed first, for the status's last row.
fn hints(r: &Review) -> Vec<String> {
    let t = r.table();
    let n = Table::Normal;
    match &r.mode {
        Mode::Normal => Vec::new(),
        Mode::Jump(_) => vec!["ret goes there".into(), "esc stays".into()],
        Mode::QuitPrompt if r.conflict => vec![
            hint(r, n, Action::Quit, "quits anyway"),
            hint(r, n, Action::Cancel, "stays"),
            hint(r, n, Action::Reload, "reloads"),
        ],
        Mode::QuitPrompt => vec![
            hint(r, n, Action::Export, "exports and quits"),
            hint(r, n, Action::Quit, "quits anyway"),
            hint(r, n, Action::Cancel, "stays"),
        ],
        Mode::Registration(_) => vec![
            hint(r, t, Action::Confirm, "keeps"),
            hint(r, t, Action::Cancel, "cancels"),
            hint(r, t, Action::NextCorner, "next corner"),
            format!("{} 1 px", arrows(r, t, false)),
            format!("{} 0.1 px", arrows(r, t, true)),
            hint(r, t, Action::ResetRegistration, "resets"),
            format!(
                "{}/{} magnify",
                r.key_name(t, Action::MagnifyMore),
                r.key_name(t, Action::MagnifyLess)
            ),
        ],
        Mode::Anchor(_) => vec![
            hint(r, t, Action::Confirm, "keeps"),
            hint(r, t, Action::Cancel, "cancels"),
            format!("{} move", arrows(r, t, false)),
            format!("{} fine", arrows(r, t, true)),
        ],
        Mode::Region(_) => {
            let to = r
                .element()
                .map_or_else(|| "a new element".into(), |e| format!("element {}", e.id()));
            vec![
                hint(r, t, Action::Confirm, &format!("gives to {to}")),
                hint(r, t, Action::GiveToNew, "to a new one"),
                hint(r, t, Action::CopyToNew, "copies to a new one"),
                hint(r, t, Action::Cancel, "cancels"),
                format!("{} move", arrows(r, t, false)),
                format!(
                    "{}/{} size",
                    r.key_name(t, Action::GrowBox),
                    r.key_name(t, Action::ShrinkBox)
                ),
                hint(r, t, Action::ToggleLasso, "lasso"),
                hint(r, t, Action::AddPoint, "adds a point"),
                "or drag the mouse".into(),
            ]
        }
    }
}

fn mode_badge(r: &Review) -> &'static str {
    match &r.mode {
        Mode::Normal => " REVIEW ",
        Mode::Jump(_) => " GO TO ",
        Mode::Registration(_) => " REGISTRATION ",
        Mode::Anchor(_) => " ANCHOR ",
        Mode::Region(_) => " REGION ",
        Mode::QuitPrompt => " QUIT? ",
    }
}

/// The status area's rows at `width`: the badge and message (up to two rows, cut with "…"
/// beyond), then the mode's keys on a row of their own, as many as fit.
fn status_lines(r: &Review, width: u16) -> Vec<Line<'static>> {
    let width = usize::from(width.max(1));
    let mut badges = vec![Span::styled(
        mode_badge(r),
        Style::new().bg(Color::Yellow).fg(Color::Black),
    )];
    for (on, text, bg) in [
        (r.read_only.is_some(), " READ-ONLY ", Color::Magenta),
        (r.conflict, " CHANGED ON DISK ", Color::Red),
        (r.unsaved, " NOT SAVED ", Color::Red),
    ] {
        if on {
            badges.push(Span::raw(" "));
            badges.push(Span::styled(text, Style::new().bg(bg).fg(Color::White)));
        }
    }
    badges.push(Span::raw(" "));
    let used: usize = badges.iter().map(|s| s.content.chars().count()).sum();
    let words = wrap(&r.status, width, used, 2);
    let mut lines = Vec::new();
    for (i, w) in words.into_iter().enumerate() {
        if i == 0 {
            let mut spans = std::mem::take(&mut badges);
            spans.push(Span::raw(w));
            lines.push(Line::from(spans));
        } else {
            lines.push(Line::raw(w));
        }
    }
    if lines.is_empty() {
        lines.push(Line::from(badges));
    }
    let hs = hints(r);
    if !hs.is_empty() {
        let mut row = String::new();
        for h in hs {
            let add = if row.is_empty() {
                h
            } else {
                format!(" · {h}")
            };
            if row.chars().count() + add.chars().count() > width {
                break;
            }
            row += &add;
        }
        lines.push(Line::styled(row, Style::new().fg(Color::Cyan)));
    } else if lines.len() == 1 && r.display.images {
        // Two rows always, so the layout does not jump as messages come and go.
        lines.push(Line::raw(""));
    }
    lines
}

/// `text` broken into at most `rows` rows of `width` (the first has `first_used` taken), at
/// spaces where it can; a cut text ends in "…".
fn wrap(text: &str, width: usize, first_used: usize, rows: usize) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut line = String::new();
    let room = |n: usize| {
        if n == 0 {
            width.saturating_sub(first_used)
        } else {
            width
        }
    };
    for word in text.split(' ') {
        let len = line.chars().count();
        let add = word.chars().count() + usize::from(len > 0);
        if len + add <= room(out.len()) {
            if len > 0 {
                line.push(' ');
            }
            line.push_str(word);
            continue;
        }
        if len > 0 {
            out.push(std::mem::take(&mut line));
        }
        word.clone_into(&mut line);
        while line.chars().count() > room(out.len()) {
            let head: String = line.chars().take(room(out.len())).collect();
            let tail: String = line.chars().skip(room(out.len())).collect();
            out.push(head);
            line = tail;
        }
    }
    if !line.is_empty() {
        out.push(line);
    }
    if out.len() > rows {
        out.truncate(rows);
        let last = out.last_mut().expect("rows > 0");
        let keep = room(rows - 1).saturating_sub(1);
        *last = last.chars().take(keep).collect::<String>() + "…";
    }
    out
}

impl Review {
    fn title(&self, area: Rect, buf: &mut Buffer) {
        Paragraph::new(title_text(self, usize::from(area.width)))
            .style(
                Style::new()
                    .bg(Color::Blue)
                    .fg(Color::White)
                    .add_modifier(Modifier::BOLD),
            )
            .render(area, buf);
    }

    fn banner(&self, area: Rect, buf: &mut Buffer) {
        let w = &self.session.proposal.warnings;
        if area.height == 0 || w.is_empty() {
            return;
        }
        let key = self.key_name(Table::Normal, Action::ToggleWarnings);
        let more = format!(" ({key}: all {})", w.len());
        let room = usize::from(area.width).saturating_sub(more.chars().count() + 3);
        let mut first: String = w[0].chars().take(room).collect();
        if w[0].chars().count() > room {
            first.pop();
            first.push('…');
        }
        Paragraph::new(format!(" ⚠ {first}{more}"))
            .style(Style::new().bg(Color::Yellow).fg(Color::Black))
            .render(area, buf);
    }

    fn list(&self, area: Rect, buf: &mut Buffer) {
        let block = list_block();
        let inner = block.inner(area);
        block.render(area, buf);
        let w = usize::from(inner.width);
        // Columns by what fits: id, strokes, area, keyframe, frames, state, role, members.
        let wide = w >= 60;
        let strokes = w >= 44;
        let head = format!(
            "{:>4}{} {:>7} {:>6}{} {:<8} {:<5}",
            "id",
            if strokes { " str" } else { "" },
            "area",
            "key",
            if wide { "     frames" } else { "" },
            "state",
            "role"
        );
        let mut lines = vec![Line::styled(head, Style::new().add_modifier(Modifier::DIM))];
        let (first, rows) = list_window(self, inner);
        for (i, e) in self
            .derived
            .elements
            .iter()
            .enumerate()
            .skip(first)
            .take(rows)
        {
            let members = if e.members.len() > 1 {
                format!(
                    " +{}",
                    e.members[1..]
                        .iter()
                        .map(ToString::to_string)
                        .collect::<Vec<_>>()
                        .join("+")
                )
            } else {
                String::new()
            };
            let mut style = Style::new().fg(state_colour(e.state));
            if i == self.selected {
                style = style.add_modifier(Modifier::REVERSED);
            }
            let area_s = if e.edited() {
                format!("~{}", e.area)
            } else {
                e.area.to_string()
            };
            lines.push(Line::styled(
                format!(
                    "{:>4}{} {:>7} {:>6}{} {:<8} {:<5}{members}",
                    e.id(),
                    if strokes {
                        format!(" {:>3}", e.strokes)
                    } else {
                        String::new()
                    },
                    area_s,
                    e.keyframe,
                    if wide {
                        format!(" {:>10}", format!("{}–{}", e.first_frame, e.last_frame))
                    } else {
                        String::new()
                    },
                    e.state.label(),
                    e.role.label()
                ),
                style,
            ));
        }
        if self.derived.elements.is_empty() {
            lines.push(Line::raw("the pipeline proposed no elements"));
        }
        Paragraph::new(lines).render(inner, buf);
    }

    /// With `--no-images`: the selected element, speck, registration or region in words.
    fn details(&self, area: Rect, buf: &mut Buffer) {
        let block = Block::new().borders(Borders::ALL).title(" selected ");
        let inner = block.inner(area);
        block.render(area, buf);
        let mut lines: Vec<String> = Vec::new();
        if let Some(e) = self.element() {
            let b = e.bbox_px;
            lines.push(format!("element {} · {}", e.id(), e.state.label()));
            lines.push(format!("role {}, {} stroke(s)", e.role.label(), e.strokes));
            lines.push(format!(
                "painted in frames {}–{}",
                e.first_frame, e.last_frame
            ));
            lines.push(format!("keyframe {}", e.keyframe));
            lines.push(format!("{}×{} px at ({}, {})", b.width, b.height, b.x, b.y));
            lines.push(format!(
                "{}{} ink px",
                if e.edited() { "≈" } else { "" },
                e.area
            ));
            if e.members.len() > 1 {
                let m: Vec<String> = e.members.iter().map(ToString::to_string).collect();
                lines.push(format!("merges {}", m.join(" + ")));
            }
        }
        if let Some(s) = self.speck.and_then(|i| self.session.proposal.specks.get(i)) {
            lines.push(String::new());
            lines.push(format!(
                "speck at frame {}, ({:.0}, {:.0})",
                s.frame, s.centre.x, s.centre.y
            ));
        }
        if let Mode::Registration(e) = &self.mode {
            lines.push(String::new());
            lines.push(e.figure.clone());
        }
        Paragraph::new(lines.join("\n"))
            .wrap(Wrap { trim: false })
            .render(inner, buf);
    }

    fn status_line(&self, area: Rect, buf: &mut Buffer) {
        Paragraph::new(status_lines(self, area.width)).render(area, buf);
    }

    fn warnings_overlay(&self, area: Rect, buf: &mut Buffer) {
        let w = area.width.saturating_sub(4);
        let lines: Vec<Line> = self
            .session
            .proposal
            .warnings
            .iter()
            .map(|t| Line::raw(format!("⚠ {t}")))
            .collect();
        let h = (lines.len() as u16 * 2 + 2).min(area.height.saturating_sub(4));
        let r = Rect::new(area.x + 2, area.y + 2, w, h);
        Clear.render(r, buf);
        let key = self.key_name(Table::Normal, Action::ToggleWarnings);
        let cancel = self.key_name(Table::Normal, Action::Cancel);
        let block = Block::new().borders(Borders::ALL).title(format!(
            " the pipeline's warnings ({key} or {cancel} closes) "
        ));
        let inner = block.inner(r);
        block.render(r, buf);
        Paragraph::new(lines)
            .wrap(Wrap { trim: true })
            .render(inner, buf);
    }

    /// Every binding as (table, keys, label, action name), filtered by the help's filter.
    fn help_rows(&self) -> Vec<(Table, String, &'static str, String)> {
        let filter = self
            .help
            .as_ref()
            .map(|h| h.filter.to_lowercase())
            .unwrap_or_default();
        let mut rows = Vec::new();
        for table in Table::ALL {
            for (action, ks) in self.keymap.bindings(table) {
                let ks: Vec<String> = ks.iter().map(ToString::to_string).collect();
                let keys = ks.join(" ");
                let name = action.name().unwrap_or_default();
                let hay =
                    format!("{keys} {} {name} {}", action.label(), table.name()).to_lowercase();
                if filter.is_empty() || hay.contains(&filter) {
                    rows.push((table, keys, action.label(), name));
                }
            }
        }
        rows
    }

    fn help_overlay(&self, area: Rect, buf: &mut Buffer) {
        let Some(help) = &self.help else { return };
        let w = area.width.saturating_sub(4).min(110);
        let h = area.height.saturating_sub(2);
        let r = Rect::new(area.x + (area.width - w) / 2, area.y + 1, w, h);
        Clear.render(r, buf);
        let block = Block::new()
            .borders(Borders::ALL)
            .title(" keys · type to filter · ↑↓ PgUp PgDn scroll · esc closes ");
        let inner = block.inner(r);
        block.render(r, buf);
        let rows = self.help_rows();
        let total: usize = Table::ALL
            .iter()
            .map(|t| self.keymap.bindings(*t).len())
            .sum();
        let mut lines: Vec<Line> = Vec::new();
        let mut table = None;
        let key_w = rows
            .iter()
            .map(|r| r.1.chars().count())
            .max()
            .unwrap_or(0)
            .min(20);
        for (t, keys, label, name) in &rows {
            if table != Some(*t) {
                table = Some(*t);
                lines.push(Line::styled(
                    format!("[{}]", t.name()),
                    Style::new().add_modifier(Modifier::BOLD),
                ));
            }
            let mut spans = vec![
                Span::styled(format!("{keys:>key_w$}  "), Style::new().fg(Color::Yellow)),
                Span::raw(*label),
            ];
            if inner.width > 70 {
                spans.push(Span::styled(
                    format!("  {name}"),
                    Style::new().add_modifier(Modifier::DIM),
                ));
            }
            lines.push(Line::from(spans));
        }
        let view = usize::from(inner.height.saturating_sub(1)).max(1);
        let top = help.scroll.min(lines.len().saturating_sub(view));
        let shown = lines.len().min(top + view);
        let head = format!(
            "filter: {}▏  {} of {total} bindings{}",
            help.filter,
            rows.len(),
            if lines.len() > view {
                format!(", lines {}–{} of {}", top + 1, shown, lines.len())
            } else {
                String::new()
            }
        );
        let mut out = vec![Line::styled(head, Style::new().fg(Color::Cyan))];
        out.extend(lines.into_iter().skip(top).take(view));
        if rows.is_empty() {
            out.push(Line::raw(
                "no binding matches; backspace or esc clears the filter",
            ));
        }
        Paragraph::new(out).render(inner, buf);
    }
}

/// The colour of an element state, alike in the list, outlines and timeline.
#[must_use]
pub fn state_colour(s: ElementState) -> Color {
    match s {
        ElementState::Proposed => Color::White,
        ElementState::Accepted => Color::Green,
        ElementState::Rejected => Color::Red,
    }
}

/// The whole screen as text, one line per row, for tests and benchmarks.
#[must_use]
pub fn text(buf: &Buffer) -> String {
    let area = buf.area;
    let mut out = String::with_capacity(usize::from(area.width + 1) * usize::from(area.height));
    for y in area.top()..area.bottom() {
        for x in area.left()..area.right() {
            out.push_str(buf[(x, y)].symbol());
        }
        let trimmed = out.trim_end_matches(' ').len();
        out.truncate(trimmed);
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::wrap;

    #[test]
    fn wrapping_breaks_at_spaces_and_marks_a_cut() {
        assert_eq!(wrap("a bb ccc", 5, 0, 2), ["a bb", "ccc"]);
        assert_eq!(wrap("a bb ccc dddd", 5, 0, 2), ["a bb", "ccc…"]);
        assert_eq!(wrap("abcdefgh", 5, 2, 3), ["abc", "defgh"]);
    }
}
