//! Drawing a [`Review`] into a ratatui buffer: title, the large picture with overlays, the
//! element list, the small pictures (rectified paper, scan, element), the timeline, the
//! status line and the help overlay. Views read the state and never change it.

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
use super::{MIN_SIZE, Mode, Review};

pub use panes::Pane;

impl Widget for &Review {
    fn render(self, area: Rect, buf: &mut Buffer) {
        if area.width < MIN_SIZE.0 || area.height < MIN_SIZE.1 {
            too_small(area, buf);
            return;
        }
        let [title, middle, time, status] = Layout::vertical([
            Constraint::Length(1),
            Constraint::Min(10),
            Constraint::Length(4),
            // Two rows, so a long message (a drop reason, an export result) is read whole.
            Constraint::Length(2),
        ])
        .areas(area);
        self.title(title, buf);
        let [big, side] =
            Layout::horizontal([Constraint::Percentage(58), Constraint::Percentage(42)])
                .areas(middle);
        panes::big(self, big, buf);
        let [list, small] =
            Layout::vertical([Constraint::Percentage(45), Constraint::Percentage(55)]).areas(side);
        self.list(list, buf);
        let [a, b, c] = Layout::horizontal([Constraint::Ratio(1, 3); 3]).areas(small);
        panes::small(self, Pane::Paper, a, buf);
        panes::small(self, Pane::Scan, b, buf);
        panes::small(self, Pane::Element, c, buf);
        timeline::render(self, time, buf);
        self.status_line(status, buf);
        if self.help {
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

impl Review {
    fn title(&self, area: Rect, buf: &mut Buffer) {
        let count = |s| {
            self.derived
                .elements
                .iter()
                .filter(|e| e.state == s)
                .count()
        };
        let seg = self.segment().map_or_else(String::new, |s| {
            format!(" · segment {}/{}", s + 1, self.derived.registration.len())
        });
        let text = format!(
            " sumie · {} · frame {}/{} · {:.2} s{seg} · {} accepted, {} rejected, {} to review",
            self.name,
            self.frame,
            self.last_frame(),
            self.frame as f64 / self.fps(),
            count(ElementState::Accepted),
            count(ElementState::Rejected),
            count(ElementState::Proposed),
        );
        Paragraph::new(text)
            .style(
                Style::new()
                    .bg(Color::Blue)
                    .fg(Color::White)
                    .add_modifier(Modifier::BOLD),
            )
            .render(area, buf);
    }

    fn list(&self, area: Rect, buf: &mut Buffer) {
        let block = Block::new().borders(Borders::ALL).title(" elements ");
        let inner = block.inner(area);
        block.render(area, buf);
        let rows = usize::from(inner.height.saturating_sub(1));
        let first = self.selected.saturating_sub(rows.saturating_sub(1));
        let mut lines = vec![Line::styled(
            format!(
                "{:>3} {:>5} {:>3} {:>7} {:>6}  {}",
                "id", "order", "str", "area", "key", "state"
            ),
            Style::new().add_modifier(Modifier::DIM),
        )];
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
            let colour = state_colour(e.state);
            let mut style = Style::new().fg(colour);
            if i == self.selected {
                style = style.add_modifier(Modifier::REVERSED);
            }
            lines.push(Line::styled(
                format!(
                    "{:>3} {:>5} {:>3} {:>7} {:>6}  {}{members}",
                    e.id(),
                    e.order,
                    e.strokes,
                    e.area,
                    e.keyframe,
                    e.state.label()
                ),
                style,
            ));
        }
        if self.derived.elements.is_empty() {
            lines.push(Line::raw("the pipeline proposed no elements"));
        }
        Paragraph::new(lines).render(inner, buf);
    }

    fn status_line(&self, area: Rect, buf: &mut Buffer) {
        let mode = match &self.mode {
            Mode::Normal => " REVIEW ",
            Mode::Jump(_) => " GO TO ",
            Mode::Registration(_) => " REGISTRATION ",
            Mode::Anchor(_) => " ANCHOR ",
        };
        let mut spans = vec![
            Span::styled(mode, Style::new().bg(Color::Yellow).fg(Color::Black)),
            Span::raw(" "),
        ];
        if self.conflict {
            spans.push(Span::styled(
                " CHANGED ON DISK ",
                Style::new().bg(Color::Red).fg(Color::White),
            ));
            spans.push(Span::raw(" "));
        }
        spans.push(Span::raw(self.status.clone()));
        Paragraph::new(Line::from(spans))
            .wrap(Wrap { trim: false })
            .render(area, buf);
    }

    fn help_overlay(&self, area: Rect, buf: &mut Buffer) {
        let w = area.width.saturating_sub(6).min(150);
        let h = area.height.saturating_sub(4);
        let r = Rect::new(area.x + (area.width - w) / 2, area.y + 2, w, h);
        Clear.render(r, buf);
        let block = Block::new()
            .borders(Borders::ALL)
            .title(" keys (any key closes; `sumie keys` prints them) ");
        let inner = block.inner(r);
        block.render(r, buf);
        let mut raw: Vec<(String, &str)> = Vec::new();
        for table in Table::ALL {
            raw.push((format!("[{}]", table.name()), ""));
            for (action, ks) in self.keymap.bindings(table) {
                let ks: Vec<String> = ks.iter().map(ToString::to_string).collect();
                raw.push((ks.join(" "), action.label()));
            }
        }
        let key_w = raw
            .iter()
            .map(|(k, _)| k.chars().count())
            .max()
            .unwrap_or(0)
            .min(18);
        let label_w = raw
            .iter()
            .map(|(_, l)| l.chars().count())
            .max()
            .unwrap_or(0);
        let entries: Vec<Line> = raw
            .iter()
            .map(|(k, l)| {
                if l.is_empty() {
                    Line::styled(k.clone(), Style::new().add_modifier(Modifier::BOLD))
                } else {
                    Line::from(vec![
                        Span::styled(format!("{k:>key_w$} "), Style::new().fg(Color::Yellow)),
                        Span::raw(*l),
                    ])
                }
            })
            .collect();
        let rows = usize::from(inner.height).max(1);
        let col_w = (key_w + label_w + 3) as u16;
        let cols = usize::from((inner.width / col_w).max(1));
        let shown = rows * cols;
        for (c, chunk) in entries.chunks(rows).take(cols).enumerate() {
            let x = inner.x + c as u16 * col_w;
            let width = col_w.min(inner.right().saturating_sub(x));
            Paragraph::new(chunk.to_vec()).render(Rect::new(x, inner.y, width, inner.height), buf);
        }
        if entries.len() > shown {
            let note = format!("… {} more: sumie keys lists all", entries.len() - shown);
            let at = Rect::new(inner.x, inner.bottom().saturating_sub(1), inner.width, 1);
            Clear.render(at, buf);
            Paragraph::new(note).render(at, buf);
        }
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
