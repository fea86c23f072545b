//! The session list (`sumie ROOT`): the sessions a folder holds with the state of each, for a
//! curator choosing what to open. Pure like the review: rows in, keys in, an effect out.

use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Borders, Paragraph, Widget};

use super::action::Action;
use super::keymap::{Code, Key, Keymap, Table};

/// One session (or failed capture) in the list.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub name: String,
    /// new, auto, reviewed, exported or failed.
    pub state: String,
    pub elements: Option<usize>,
    pub decisions: usize,
    /// Why it failed, or anything else worth a glance.
    pub note: String,
    /// It has a session folder to open.
    pub openable: bool,
}

/// What the list asks the runtime to do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ListEffect {
    /// Open row `n` in the review.
    Open(usize),
    /// Read the folder again.
    Refresh,
    Quit,
}

/// The list's state.
#[derive(Clone, Debug)]
pub struct Listing {
    pub root: String,
    pub rows: Vec<Row>,
    pub selected: usize,
    pub status: String,
    pub keymap: Keymap,
}

impl Listing {
    #[must_use]
    pub fn new(root: &str, rows: Vec<Row>, keymap: Keymap) -> Self {
        let status = format!(
            "{} sessions; ↑/↓ choose, ret opens, {} reads the folder again, {} quits",
            rows.len(),
            keymap
                .key_for(Table::Normal, Action::Reload)
                .map_or_else(|| "reload".into(), |k| k.to_string()),
            keymap
                .key_for(Table::Normal, Action::Quit)
                .map_or_else(|| "quit".into(), |k| k.to_string()),
        );
        Self {
            root: root.to_owned(),
            rows,
            selected: 0,
            status,
            keymap,
        }
    }

    /// New rows (after a refresh), keeping the selection on the same name where it can.
    pub fn replace(&mut self, rows: Vec<Row>) {
        let name = self.rows.get(self.selected).map(|r| r.name.clone());
        self.rows = rows;
        self.selected = name
            .and_then(|n| self.rows.iter().position(|r| r.name == n))
            .unwrap_or(0)
            .min(self.rows.len().saturating_sub(1));
    }

    /// One key; the effect it asks for, if any.
    pub fn press(&mut self, key: Key) -> Option<ListEffect> {
        if key.code == Code::Enter {
            return match self.rows.get(self.selected) {
                Some(r) if r.openable => Some(ListEffect::Open(self.selected)),
                Some(r) => {
                    self.status = format!("{} has no session to open: {}", r.name, r.note);
                    None
                }
                None => None,
            };
        }
        match self.keymap.lookup(Table::Normal, key) {
            Some(Action::SelectNextElement | Action::NextFrame) => {
                self.selected = (self.selected + 1).min(self.rows.len().saturating_sub(1));
                None
            }
            Some(Action::SelectPrevElement | Action::PrevFrame) => {
                self.selected = self.selected.saturating_sub(1);
                None
            }
            Some(Action::Reload) => Some(ListEffect::Refresh),
            Some(Action::Quit | Action::Cancel) => Some(ListEffect::Quit),
            _ => None,
        }
    }
}

fn state_colour(state: &str) -> Color {
    match state {
        "new" => Color::Yellow,
        "auto" => Color::LightGreen,
        "reviewed" => Color::Cyan,
        "exported" => Color::Green,
        "failed" => Color::Red,
        _ => Color::White,
    }
}

impl Widget for &Listing {
    fn render(self, area: Rect, buf: &mut Buffer) {
        let [title, body, status] = Layout::vertical([
            Constraint::Length(1),
            Constraint::Min(3),
            Constraint::Length(1),
        ])
        .areas(area);
        Paragraph::new(format!(" sumie · sessions in {}", self.root))
            .style(
                Style::new()
                    .bg(Color::Blue)
                    .fg(Color::White)
                    .add_modifier(Modifier::BOLD),
            )
            .render(title, buf);
        let block = Block::new().borders(Borders::ALL);
        let inner = block.inner(body);
        block.render(body, buf);
        let mut lines = vec![Line::styled(
            format!(
                "{:<28} {:<9} {:>8} {:>9}  {}",
                "session", "state", "elements", "decisions", "note"
            ),
            Style::new().add_modifier(Modifier::DIM),
        )];
        let rows = usize::from(inner.height.saturating_sub(1));
        let first = self.selected.saturating_sub(rows.saturating_sub(1));
        for (i, r) in self.rows.iter().enumerate().skip(first).take(rows) {
            let mut style = Style::new().fg(state_colour(&r.state));
            if i == self.selected {
                style = style.add_modifier(Modifier::REVERSED);
            }
            lines.push(Line::styled(
                format!(
                    "{:<28} {:<9} {:>8} {:>9}  {}",
                    r.name,
                    r.state,
                    r.elements.map_or_else(|| "–".into(), |n| n.to_string()),
                    r.decisions,
                    r.note
                ),
                style,
            ));
        }
        if self.rows.is_empty() {
            lines.push(Line::raw("no sessions here yet"));
        }
        Paragraph::new(lines).render(inner, buf);
        Paragraph::new(self.status.clone()).render(status, buf);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::review::keymap::keys;

    fn row(name: &str, state: &str, openable: bool) -> Row {
        Row {
            name: name.into(),
            state: state.into(),
            elements: Some(3),
            decisions: 0,
            note: if openable {
                String::new()
            } else {
                "no paper in view".into()
            },
            openable,
        }
    }

    #[test]
    fn arrows_choose_and_return_opens_only_what_can_be_opened() {
        let mut l = Listing::new(
            "/r",
            vec![
                row("a", "new", true),
                row("b", "failed", false),
                row("c", "exported", true),
            ],
            Keymap::default_map(),
        );
        let mut press = |s: &str| {
            keys(s)
                .unwrap()
                .into_iter()
                .filter_map(|k| l.press(k))
                .collect::<Vec<_>>()
        };
        assert_eq!(press("<down><down><down><ret>"), [ListEffect::Open(2)]);
        assert_eq!(press("<up><ret>"), []);
        assert_eq!(press("Lq"), [ListEffect::Refresh, ListEffect::Quit]);
        assert_eq!(l.status, "b has no session to open: no paper in view");
    }

    #[test]
    fn a_refresh_keeps_the_selection_on_the_same_session() {
        let mut l = Listing::new(
            "/r",
            vec![row("a", "new", true), row("b", "new", true)],
            Keymap::default_map(),
        );
        l.selected = 1;
        l.replace(vec![
            row("0", "new", true),
            row("a", "new", true),
            row("b", "reviewed", true),
        ]);
        assert_eq!(l.selected, 2);
    }
}
