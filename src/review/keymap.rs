//! Keys and keymaps: the helix-style key syntax (`C-s`, `S-left`, `?`), the TOML keymap files
//! (one table per mode of `key = "action"` pairs), and merging a user's file over the default
//! one key at a time. Errors name the file, the line and the nearest valid action.

use std::collections::BTreeMap;
use std::fmt;

use thiserror::Error;

use super::action::Action;

/// The keymap shipped as the default.
pub const DEFAULT: &str = include_str!("../../keymaps/default.toml");
/// The vim-flavoured keymap (`--keymap keymaps/vim.toml`, or copy it to the config folder).
pub const VIM: &str = include_str!("../../keymaps/vim.toml");

/// A key without the terminal library's types, so the review stays pure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Key {
    pub code: Code,
    pub ctrl: bool,
    pub alt: bool,
    /// Shift for non-character keys; a character carries its own case.
    pub shift: bool,
}

/// The key itself.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Code {
    Char(char),
    Left,
    Right,
    Up,
    Down,
    Home,
    End,
    PageUp,
    PageDown,
    Enter,
    Esc,
    Tab,
    BackTab,
    Backspace,
    Delete,
    F(u8),
}

const NAMED: &[(&str, Code)] = &[
    ("left", Code::Left),
    ("right", Code::Right),
    ("up", Code::Up),
    ("down", Code::Down),
    ("home", Code::Home),
    ("end", Code::End),
    ("pageup", Code::PageUp),
    ("pagedown", Code::PageDown),
    ("ret", Code::Enter),
    ("enter", Code::Enter),
    ("esc", Code::Esc),
    ("tab", Code::Tab),
    ("backtab", Code::BackTab),
    ("backspace", Code::Backspace),
    ("del", Code::Delete),
    ("space", Code::Char(' ')),
    ("minus", Code::Char('-')),
];

impl Key {
    /// A plain key.
    #[must_use]
    pub fn plain(code: Code) -> Self {
        Self {
            code,
            ctrl: false,
            alt: false,
            shift: false,
        }
    }

    /// Parses helix's syntax: `a`, `A`, `?`, `space`, `ret`, `C-s`, `S-left`, `A-x`, `F5`.
    #[must_use]
    pub fn parse(s: &str) -> Option<Self> {
        let mut key = Self::plain(Code::Esc);
        let mut rest = s;
        while rest.len() > 2 && rest.as_bytes()[1] == b'-' {
            match rest.as_bytes()[0] {
                b'C' => key.ctrl = true,
                b'A' => key.alt = true,
                b'S' => key.shift = true,
                _ => return None,
            }
            rest = &rest[2..];
        }
        let mut chars = rest.chars();
        key.code = match (chars.next(), chars.next()) {
            (Some(c), None) => Code::Char(c),
            _ => {
                if let Some((_, c)) = NAMED.iter().find(|(n, _)| *n == rest) {
                    *c
                } else if let Some(n) = rest.strip_prefix('F').and_then(|n| n.parse().ok()) {
                    Code::F(n)
                } else {
                    return None;
                }
            }
        };
        Some(key.normalised())
    }

    /// One form per key: a shifted letter is the capital letter, shift-tab is backtab.
    #[must_use]
    pub fn normalised(mut self) -> Self {
        match self.code {
            Code::Char(c) if self.shift => {
                self.code = Code::Char(c.to_ascii_uppercase());
                self.shift = false;
            }
            Code::Tab if self.shift => {
                self.code = Code::BackTab;
                self.shift = false;
            }
            Code::BackTab => self.shift = false,
            _ => {}
        }
        self
    }
}

impl fmt::Display for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (on, p) in [(self.ctrl, "C-"), (self.alt, "A-"), (self.shift, "S-")] {
            if on {
                f.write_str(p)?;
            }
        }
        match self.code {
            Code::Char(' ') => f.write_str("space"),
            Code::Char(c) => write!(f, "{c}"),
            Code::F(n) => write!(f, "F{n}"),
            c => f.write_str(NAMED.iter().find(|(_, k)| *k == c).map_or("?", |(n, _)| n)),
        }
    }
}

/// Splits a key string as tests and docs write it: `ab<C-s><S-left>` is a, b, C-s, S-left.
pub fn keys(s: &str) -> Result<Vec<Key>, KeymapError> {
    let mut out = Vec::new();
    let mut it = s.char_indices();
    while let Some((i, c)) = it.next() {
        if c == '<'
            && let Some(end) = s[i..].find('>').filter(|&e| e > 1)
        {
            let name = &s[i + 1..i + end];
            out.push(Key::parse(name).ok_or_else(|| KeymapError::Key {
                file: "key string".into(),
                line: 1,
                key: name.into(),
            })?);
            for _ in 0..end {
                it.next();
            }
        } else {
            out.push(Key::plain(Code::Char(c)));
        }
    }
    Ok(out)
}

/// The modes a keymap file has a table for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Table {
    Normal,
    Registration,
    Anchor,
    Region,
}

impl Table {
    pub const ALL: [Table; 4] = [Self::Normal, Self::Registration, Self::Anchor, Self::Region];

    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Normal => "normal",
            Self::Registration => "registration",
            Self::Anchor => "anchor",
            Self::Region => "region",
        }
    }
}

/// Why a keymap file was refused.
#[derive(Debug, Error, PartialEq)]
pub enum KeymapError {
    #[error("{file}: not a keymap: {message}")]
    Syntax { file: String, message: String },
    #[error(
        "{file}:{line}: unknown table [{table}]; the tables are [normal], [registration], [anchor] and [region]"
    )]
    Table {
        file: String,
        line: usize,
        table: String,
    },
    #[error(
        "{file}:{line}: `{key}` is not a key (write keys as a, A, ?, space, ret, esc, tab, left, C-s, S-left, F5)"
    )]
    Key {
        file: String,
        line: usize,
        key: String,
    },
    #[error(
        "{file}:{line}: unknown action `{action}`; did you mean `{nearest}`? (`sumie keys` lists them)"
    )]
    Action {
        file: String,
        line: usize,
        action: String,
        nearest: String,
    },
}

/// Bindings per mode. Lookups are by normalised key.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Keymap {
    tables: BTreeMap<Table, BTreeMap<Key, Action>>,
}

/// A value the user can write instead of an action, to remove a default binding.
const UNBIND: &str = "none";

type Raw = BTreeMap<toml::Spanned<String>, BTreeMap<toml::Spanned<String>, toml::Spanned<String>>>;

impl Keymap {
    /// The default keymap.
    #[must_use]
    pub fn default_map() -> Self {
        Self::parse(DEFAULT, "keymaps/default.toml").expect("the default keymap parses")
    }

    /// Parses one keymap file; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, KeymapError> {
        let mut map = Self::default();
        map.merge(text, file)?;
        Ok(map)
    }

    /// Lays `text`'s bindings over these, one key at a time (`"none"` removes one).
    pub fn merge(&mut self, text: &str, file: &str) -> Result<(), KeymapError> {
        let raw: Raw = toml::from_str(text).map_err(|e| KeymapError::Syntax {
            file: file.into(),
            message: e.to_string().trim().replace('\n', " "),
        })?;
        let line = |at: usize| text[..at.min(text.len())].matches('\n').count() + 1;
        for (table, binds) in raw {
            let Some(t) = Table::ALL.into_iter().find(|t| t.name() == table.get_ref()) else {
                return Err(KeymapError::Table {
                    file: file.into(),
                    line: line(table.span().start),
                    table: table.into_inner(),
                });
            };
            let dest = self.tables.entry(t).or_default();
            for (k, a) in binds {
                let at = line(k.span().start);
                let key = Key::parse(k.get_ref()).ok_or_else(|| KeymapError::Key {
                    file: file.into(),
                    line: at,
                    key: k.get_ref().clone(),
                })?;
                if a.get_ref() == UNBIND {
                    dest.remove(&key);
                    continue;
                }
                let action = Action::from_name(a.get_ref())
                    .filter(|x| Action::BINDABLE.contains(x))
                    .ok_or_else(|| KeymapError::Action {
                        file: file.into(),
                        line: line(a.span().start),
                        action: a.get_ref().clone(),
                        nearest: nearest(a.get_ref()),
                    })?;
                dest.insert(key, action);
            }
        }
        Ok(())
    }

    /// The action `key` is bound to in `table`.
    #[must_use]
    pub fn lookup(&self, table: Table, key: Key) -> Option<Action> {
        self.tables.get(&table)?.get(&key.normalised()).cloned()
    }

    /// Every binding of `table`, grouped by action in help order: (action, its keys).
    #[must_use]
    pub fn bindings(&self, table: Table) -> Vec<(Action, Vec<Key>)> {
        let Some(binds) = self.tables.get(&table) else {
            return Vec::new();
        };
        Action::BINDABLE
            .iter()
            .filter_map(|a| {
                let ks: Vec<Key> = binds
                    .iter()
                    .filter(|(_, b)| *b == a)
                    .map(|(k, _)| *k)
                    .collect();
                (!ks.is_empty()).then(|| (a.clone(), ks))
            })
            .collect()
    }

    /// The first key bound to `action` in `table`, for hints like "press ? for help".
    #[must_use]
    pub fn key_for(&self, table: Table, action: Action) -> Option<Key> {
        let binds = self.tables.get(&table)?;
        // A plain key reads best in a hint ("E exports"), so it wins over a chord.
        binds
            .iter()
            .filter(|(_, a)| **a == action)
            .map(|(k, _)| *k)
            .min_by_key(|k| (k.ctrl || k.alt, k.shift))
    }
}

/// The bindable action name closest to `name`.
fn nearest(name: &str) -> String {
    Action::BINDABLE
        .iter()
        .filter_map(Action::name)
        .min_by_key(|n| strsim::damerau_levenshtein(n, name))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_parse_in_helix_syntax_and_print_back() {
        for s in [
            "a", "A", "?", "space", "ret", "C-s", "S-left", "A-x", "F5", "backtab",
        ] {
            let k = Key::parse(s).unwrap_or_else(|| panic!("{s}"));
            assert_eq!(k.to_string(), s);
        }
        assert_eq!(Key::parse("S-a"), Key::parse("A"));
        assert_eq!(Key::parse("S-tab"), Key::parse("backtab"));
        assert_eq!(Key::parse("X-a"), None);
        assert_eq!(Key::parse("leftish"), None);
    }

    #[test]
    fn a_key_string_splits_into_keys() {
        let ks = keys("ab<C-s><S-left><").unwrap();
        let names: Vec<String> = ks.iter().map(ToString::to_string).collect();
        assert_eq!(names, ["a", "b", "C-s", "S-left", "<"]);
    }

    #[test]
    fn both_shipped_keymaps_parse_and_bind_quit_and_help() {
        let mut vim = Keymap::default_map();
        vim.merge(VIM, "keymaps/vim.toml").unwrap();
        for map in [Keymap::default_map(), vim] {
            assert!(map.key_for(Table::Normal, Action::Quit).is_some());
            assert!(map.key_for(Table::Normal, Action::ToggleHelp).is_some());
            assert!(map.key_for(Table::Registration, Action::Confirm).is_some());
            assert!(map.key_for(Table::Anchor, Action::Cancel).is_some());
        }
    }

    #[test]
    fn a_user_file_overrides_one_key_and_keeps_the_rest() {
        let mut map = Keymap::default_map();
        let right = Key::parse("right").unwrap();
        let before = map.lookup(Table::Normal, right);
        map.merge("[normal]\na = \"reject\"\nx = \"none\"\n", "user.toml")
            .unwrap();
        assert_eq!(
            map.lookup(Table::Normal, Key::parse("a").unwrap()),
            Some(Action::Reject)
        );
        assert_eq!(map.lookup(Table::Normal, Key::parse("x").unwrap()), None);
        assert_eq!(map.lookup(Table::Normal, right), before);
    }

    #[test]
    fn an_unknown_action_names_the_file_the_line_and_the_nearest_action() {
        let err =
            Keymap::parse("[normal]\na = \"accept\"\nb = \"acept\"\n", "mine.toml").unwrap_err();
        assert_eq!(
            err.to_string(),
            "mine.toml:3: unknown action `acept`; did you mean `accept`? (`sumie keys` lists them)"
        );
        let err = Keymap::parse("[normal]\n\n\"C-Q-x\" = \"quit\"\n", "mine.toml").unwrap_err();
        assert!(
            err.to_string()
                .starts_with("mine.toml:3: `C-Q-x` is not a key"),
            "{err}"
        );
        let err = Keymap::parse("[normall]\n", "mine.toml").unwrap_err();
        assert!(
            err.to_string()
                .starts_with("mine.toml:1: unknown table [normall]"),
            "{err}"
        );
        let err = Keymap::parse("[normal\n", "mine.toml").unwrap_err();
        assert!(
            err.to_string().starts_with("mine.toml: not a keymap"),
            "{err}"
        );
    }
}
