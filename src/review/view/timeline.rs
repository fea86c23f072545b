//! The timeline: the whole video across the screen, every keyframe candidate marked by its
//! state, the cursor at the current frame, and a legend.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph, Widget};

use crate::review::Review;
use crate::review::derive::CandidateState;

/// A candidate's mark, its colour, and how much it wins a shared cell.
fn mark(s: CandidateState) -> (&'static str, Color, u8) {
    match s {
        CandidateState::Accepted => ("▲", Color::Green, 5),
        CandidateState::Rejected => ("✗", Color::Red, 5),
        CandidateState::Promoted => ("★", Color::Cyan, 6),
        CandidateState::Proposed => ("│", Color::White, 4),
        CandidateState::Merged => ("◆", Color::Magenta, 3),
        CandidateState::Replaced => ("○", Color::DarkGray, 2),
        CandidateState::Dropped(_) => ("·", Color::DarkGray, 1),
    }
}

pub fn render(r: &Review, area: Rect, buf: &mut Buffer) {
    let block = Block::new().borders(Borders::TOP).title(" timeline ");
    let inner = block.inner(area);
    block.render(area, buf);
    let width = usize::from(inner.width);
    if width == 0 || inner.height < 3 {
        return;
    }
    let frames = r.session.inputs.frames.max(1);
    let cell = |f: u64| {
        ((f as f64 / frames as f64) * width as f64)
            .floor()
            .min(width as f64 - 1.0) as usize
    };
    let mut row: Vec<(&str, Color, u8)> = vec![("─", Color::DarkGray, 0); width];
    for s in &r.derived.registration {
        if s.first_frame > 0 {
            row[cell(s.first_frame)] = ("┊", Color::Yellow, 0);
        }
    }
    for (c, s) in r
        .session
        .proposal
        .candidates
        .iter()
        .zip(&r.derived.candidates)
    {
        let m = mark(*s);
        let i = cell(c.frame);
        if m.2 >= row[i].2 {
            row[i] = m;
        }
    }
    let marks: Vec<Span> = row
        .into_iter()
        .map(|(s, c, _)| Span::styled(s, Style::new().fg(c)))
        .collect();
    let at = cell(r.frame);
    let mut cursor = " ".repeat(at);
    cursor.push('^');
    let label = format!(" {} ", r.frame);
    if at + 1 + label.len() <= width {
        cursor.push_str(&label);
    } else if at >= label.len() {
        cursor = format!("{}{label}^", " ".repeat(at - label.len()));
    }
    let mut legend = Vec::new();
    for (s, name) in [
        (CandidateState::Proposed, "proposed"),
        (CandidateState::Accepted, "accepted"),
        (CandidateState::Rejected, "rejected"),
        (CandidateState::Merged, "merged"),
        (CandidateState::Promoted, "promoted"),
        (CandidateState::Replaced, "replaced"),
        (
            CandidateState::Dropped(crate::scene::DropStage::EmptyMask),
            "dropped",
        ),
    ] {
        let (m, c, _) = mark(s);
        legend.push(Span::styled(m, Style::new().fg(c)));
        legend.push(Span::raw(format!(" {name}  ")));
    }
    legend.push(Span::styled("┊", Style::new().fg(Color::Yellow)));
    legend.push(Span::raw(" camera bump"));
    Paragraph::new(vec![
        Line::from(marks),
        Line::styled(cursor, Style::new().fg(Color::Yellow)),
        Line::from(legend),
    ])
    .render(inner, buf);
}
