//! The timeline: the whole video across the screen, every keyframe candidate marked by its
//! state over the registration's segments (alternating, so many short ones still read), the
//! selected element's painting span and the ink specks, the cursor, and a legend. With
//! `--no-images` it also draws each element's painting span, one row each.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph, Widget};

use crate::review::Review;
use crate::review::derive::{CandidateState, Element};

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

fn block() -> Block<'static> {
    Block::new().borders(Borders::TOP).title(" timeline ")
}

/// The frame under column `col` of the timeline drawn in `area`.
pub fn frame_at(r: &Review, area: Rect, col: u16) -> Option<u64> {
    let inner = block().inner(area);
    if inner.width == 0 || col < inner.x || col >= inner.right() {
        return None;
    }
    let frames = r.session.inputs.frames.max(1);
    let f = ((f64::from(col - inner.x) + 0.5) / f64::from(inner.width) * frames as f64) as u64;
    Some(f.min(r.last_frame()))
}

/// Cells per frame mapping for a timeline `width` cells wide.
fn cell_of(frames: u64, width: usize) -> impl Fn(u64) -> usize {
    move |f: u64| {
        ((f as f64 / frames as f64) * width as f64)
            .floor()
            .min(width as f64 - 1.0) as usize
    }
}

/// A bar from the cell of `first` to the cell of `last`, as styled spans.
fn span_row(
    e: &Element,
    cell: &impl Fn(u64) -> usize,
    width: usize,
    style: Style,
) -> Vec<Span<'static>> {
    let (a, b) = (cell(e.first_frame), cell(e.last_frame.max(e.first_frame)));
    let k = cell(e.keyframe);
    (0..width)
        .map(|i| {
            if i == k {
                Span::styled("◆", style)
            } else if (a..=b).contains(&i) {
                Span::styled("▬", style)
            } else {
                Span::raw(" ")
            }
        })
        .collect()
}

pub fn render(r: &Review, area: Rect, buf: &mut Buffer) {
    let block = block();
    let inner = block.inner(area);
    block.render(area, buf);
    let width = usize::from(inner.width);
    if width == 0 || inner.height < 4 {
        return;
    }
    let frames = r.session.inputs.frames.max(1);
    let cell = cell_of(frames, width);
    // The segments, alternating light and heavy rules: where the camera (or sheet) moved.
    let mut row: Vec<(&str, Color, u8)> = vec![("─", Color::DarkGray, 0); width];
    for (k, s) in r.derived.registration.iter().enumerate() {
        if k % 2 == 1 {
            for slot in row
                .iter_mut()
                .take(cell(s.last_frame) + 1)
                .skip(cell(s.first_frame))
            {
                *slot = ("━", Color::Gray, 0);
            }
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
    // The selected element's painting span, and the specks.
    let mut spans: Vec<Span> = r.element().map_or_else(
        || vec![Span::raw(" "); width],
        |e| span_row(e, &cell, width, Style::new().fg(Color::Yellow)),
    );
    for (i, s) in r.session.proposal.specks.iter().enumerate() {
        let colour = if r.speck == Some(i) {
            Color::Yellow
        } else {
            Color::LightRed
        };
        spans[cell(s.frame)] = Span::styled("•", Style::new().fg(colour));
    }
    let at = cell(r.frame);
    let mut cursor = " ".repeat(at);
    cursor.push('^');
    let label = format!(" {} ", r.frame);
    if at + 1 + label.len() <= width {
        cursor.push_str(&label);
    } else if at >= label.len() {
        cursor = format!("{}{label}^", " ".repeat(at - label.len()));
    }
    let mut lines = vec![Line::from(marks), Line::from(spans)];
    // With no pictures, every element's span, around the selected one.
    let extra = usize::from(inner.height).saturating_sub(4);
    if extra > 0 {
        let n = r.derived.elements.len();
        let first = r
            .selected
            .saturating_sub(extra / 2)
            .min(n.saturating_sub(extra));
        for (i, e) in r
            .derived
            .elements
            .iter()
            .enumerate()
            .skip(first)
            .take(extra)
        {
            let mut style = Style::new().fg(crate::review::view::state_colour(e.state));
            if i == r.selected {
                style = style.add_modifier(Modifier::REVERSED);
            }
            // On the same scale as the marks above; the id right after the bar and its
            // keyframe (or before the bar where the right edge is too near).
            let mut row = span_row(e, &cell, width, style);
            let label = format!(" {}", e.id());
            let a = cell(e.first_frame);
            let k = cell(e.keyframe).max(cell(e.last_frame));
            let at = if k + 1 + label.len() <= width {
                k + 1
            } else {
                a.saturating_sub(label.len())
            };
            for (i, ch) in label.chars().enumerate() {
                if let Some(slot) = row.get_mut(at + i) {
                    *slot = Span::styled(ch.to_string(), style);
                }
            }
            lines.push(Line::from(row));
        }
    }
    lines.push(Line::styled(cursor, Style::new().fg(Color::Yellow)));
    lines.push(Line::from(legend(width)));
    Paragraph::new(lines).render(inner, buf);
}

/// The legend, in words where they fit and in short words where they do not.
fn legend(width: usize) -> Vec<Span<'static>> {
    let entries = [
        (CandidateState::Proposed, "proposed", "prop"),
        (CandidateState::Accepted, "accepted", "acc"),
        (CandidateState::Rejected, "rejected", "rej"),
        (CandidateState::Merged, "merged", "merged"),
        (CandidateState::Promoted, "promoted", "prom"),
        (CandidateState::Replaced, "replaced", "repl"),
        (
            CandidateState::Dropped(crate::scene::DropStage::EmptyMask),
            "dropped",
            "drop",
        ),
    ];
    let extras = [
        ("━─", Color::Gray, "registration segments", "segments"),
        ("▬", Color::Yellow, "element painted", "painted"),
        ("•", Color::LightRed, "speck", "speck"),
    ];
    let long: usize = entries.iter().map(|e| e.1.len() + 4).sum::<usize>()
        + extras.iter().map(|e| e.2.len() + 5).sum::<usize>();
    let short = long > width;
    let mut out = Vec::new();
    for (s, l, sl) in entries {
        let (m, c, _) = mark(s);
        out.push(Span::styled(m, Style::new().fg(c)));
        out.push(Span::raw(format!("{} ", if short { sl } else { l })));
        if !short {
            out.push(Span::raw(" "));
        }
    }
    for (m, c, l, sl) in extras {
        out.push(Span::styled(m, Style::new().fg(c)));
        out.push(Span::raw(format!("{} ", if short { sl } else { l })));
        if !short {
            out.push(Span::raw(" "));
        }
    }
    out
}
