//! Each evaluator's own keyboard shortcuts (issue 20, 14; WCAG 2.1.4 "character key
//! shortcuts"): the single-key shortcuts of the item screen can be switched off, or each
//! command given another key — a character, a named key such as `F2`, or either with `Alt+`
//! or `Ctrl+` in front. Stored per account (`users.shortcuts`, JSON; none = the defaults).
//! The digits 1 – 9 (outputs and categories), Esc and the arrow keys are not remappable; the
//! digits go off with the rest.

use serde::{Deserialize, Serialize};

/// A command of the item screen that has a key of its own.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Command {
    Correct,
    Incorrect,
    CannotJudge,
    AllCorrect,
    Comment,
    Undo,
    Flag,
    Next,
    Previous,
    NextOpen,
    List,
    Guidelines,
}

/// Every command with its default key and what it does, in the order the settings list them.
pub const COMMANDS: [(Command, &str, &str); 12] = [
    (Command::Correct, "c", "selected output is correct"),
    (Command::Incorrect, "i", "selected output is incorrect, then 1 – 9 for the error category"),
    (Command::CannotJudge, "u", "cannot judge the selected output"),
    (Command::AllCorrect, "a", "every output not yet labelled is correct"),
    (Command::Comment, "m", "write a comment on the selected output"),
    (Command::Undo, "z", "undo the last change"),
    (Command::Flag, "f", "flag the item for the researcher, with a note (Enter saves)"),
    (Command::Next, "n", "next item (→ too)"),
    (Command::Previous, "p", "previous item (← too)"),
    (Command::NextOpen, "N", "next item not done"),
    (Command::List, "l", "the list of all your items"),
    (Command::Guidelines, "?", "show or hide the guidelines"),
];

/// Keys that keep their fixed meaning and so cannot be given to a command.
const FIXED: [&str; 13] =
    ["1", "2", "3", "4", "5", "6", "7", "8", "9", "Escape", "ArrowRight", "ArrowLeft", "Tab"];
/// Named (non-character) keys a command may use.
const NAMED: [&str; 18] = [
    "F1",
    "F2",
    "F3",
    "F4",
    "F5",
    "F6",
    "F7",
    "F8",
    "F9",
    "F10",
    "F11",
    "F12",
    "Home",
    "End",
    "PageUp",
    "PageDown",
    "ArrowUp",
    "ArrowDown",
];

/// An evaluator's shortcuts: on or off, and one key per command in [`COMMANDS`] order.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct KeyMap {
    pub enabled: bool,
    pub keys: Vec<String>,
}

impl Default for KeyMap {
    fn default() -> Self {
        KeyMap { enabled: true, keys: COMMANDS.iter().map(|(_, k, _)| (*k).to_owned()).collect() }
    }
}

impl KeyMap {
    /// The stored map, or the defaults for none or for a value this build cannot read (a
    /// stored map is validated when saved, so that only happens across versions).
    pub fn from_stored(json: Option<&str>) -> KeyMap {
        json.and_then(|j| serde_json::from_str::<KeyMap>(j).ok())
            .and_then(|m| KeyMap::checked(m.enabled, m.keys).ok())
            .unwrap_or_default()
    }

    /// A map from a form: every key trimmed, present, well-formed and used once.
    pub fn checked(enabled: bool, keys: Vec<String>) -> Result<KeyMap, String> {
        if keys.len() != COMMANDS.len() {
            return Err(format!("expected {} keys, got {}", COMMANDS.len(), keys.len()));
        }
        let keys: Vec<String> = keys.into_iter().map(|k| normalise(k.trim())).collect();
        for (key, (_, _, what)) in keys.iter().zip(COMMANDS) {
            check_key(key).map_err(|e| format!("“{what}”: {e}"))?;
        }
        for (i, key) in keys.iter().enumerate() {
            if let Some(j) = keys[..i].iter().position(|k| k == key) {
                return Err(format!(
                    "“{key}” is given to both “{}” and “{}”",
                    COMMANDS[j].2, COMMANDS[i].2
                ));
            }
        }
        Ok(KeyMap { enabled, keys })
    }

    /// The key of a command.
    pub fn key(&self, command: Command) -> &str {
        let i = COMMANDS.iter().position(|(c, _, _)| *c == command).expect("every command listed");
        &self.keys[i]
    }

    /// The command a pressed key (as [`pressed`] names it) stands for.
    pub fn command(&self, pressed: &str) -> Option<Command> {
        self.keys.iter().position(|k| k == pressed).map(|i| COMMANDS[i].0)
    }
}

/// How a key press is named: `Ctrl+` and `Alt+` before the key's own value (`event.key`),
/// Shift shown by the key itself (`N`, `?`).
pub fn pressed(key: &str, ctrl: bool, alt: bool) -> String {
    let mut name = String::new();
    if ctrl {
        name.push_str("Ctrl+");
    }
    if alt {
        name.push_str("Alt+");
    }
    name.push_str(key);
    name
}

/// `ctrl+alt+x` → `Ctrl+Alt+x`: modifiers in one spelling and order, the key as typed.
fn normalise(key: &str) -> String {
    let (mut ctrl, mut alt, mut rest) = (false, false, key);
    loop {
        let lower = rest.to_ascii_lowercase();
        if lower.starts_with("ctrl+") && rest.len() > 5 {
            ctrl = true;
            rest = &rest[5..];
        } else if lower.starts_with("alt+") && rest.len() > 4 {
            alt = true;
            rest = &rest[4..];
        } else {
            break;
        }
    }
    pressed(rest, ctrl, alt)
}

fn check_key(key: &str) -> Result<(), String> {
    let base = key.trim_start_matches("Ctrl+").trim_start_matches("Alt+");
    let modified = base.len() != key.len();
    if base.is_empty() {
        return Err("no key given".to_owned());
    }
    let mut chars = base.chars();
    let single = chars.next().is_some() && chars.next().is_none();
    if single && base.chars().any(|c| c.is_control() || c.is_whitespace()) {
        return Err("a space or control character cannot be a shortcut".to_owned());
    }
    if !single && !NAMED.contains(&base) {
        return Err(format!(
            "“{base}” is not a key: use one character or one of {}",
            NAMED.join(", ")
        ));
    }
    if !modified && FIXED.contains(&base) {
        return Err(format!("“{base}” keeps its own meaning on the item screen"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(changes: &[(usize, &str)]) -> Vec<String> {
        let mut keys = KeyMap::default().keys;
        for (i, k) in changes {
            keys[*i] = (*k).to_owned();
        }
        keys
    }

    #[test]
    fn maps_are_checked_with_one_sentence_per_fault() {
        let check = |keys: Vec<String>, expected: Result<(), &str>| {
            let got = KeyMap::checked(true, keys.clone()).map(|_| ());
            assert_eq!(got, expected.map_err(str::to_owned), "{keys:?}");
        };
        check(KeyMap::default().keys, Ok(()));
        check(with(&[(0, "k"), (7, "F2"), (8, "alt+p")]), Ok(()));
        check(with(&[(0, "")]), Err("“selected output is correct”: no key given"));
        check(
            with(&[(0, "i")]),
            Err(
                "“i” is given to both “selected output is correct” and “selected output is incorrect, then 1 – 9 for the error category”",
            ),
        );
        check(
            with(&[(5, "3")]),
            Err("“undo the last change”: “3” keeps its own meaning on the item screen"),
        );
        check(with(&[(5, "Ctrl+3")]), Ok(()));
        check(
            with(&[(5, "undo")]),
            Err(
                "“undo the last change”: “undo” is not a key: use one character or one of F1, F2, F3, F4, F5, F6, F7, F8, F9, F10, F11, F12, Home, End, PageUp, PageDown, ArrowUp, ArrowDown",
            ),
        );
        check(
            with(&[(5, "\u{7}")]),
            Err("“undo the last change”: a space or control character cannot be a shortcut"),
        );
        check(vec!["c".into()], Err("expected 12 keys, got 1"));
    }

    #[test]
    fn presses_find_their_command_in_any_modifier_spelling() {
        let map = KeyMap::checked(true, with(&[(0, "ctrl+ALT+k"), (7, "F2")])).unwrap();
        assert_eq!(map.key(Command::Correct), "Ctrl+Alt+k");
        assert_eq!(map.command(&pressed("k", true, true)), Some(Command::Correct));
        assert_eq!(map.command(&pressed("k", false, false)), None);
        assert_eq!(map.command("F2"), Some(Command::Next));
        assert_eq!(map.command("N"), Some(Command::NextOpen));
        assert_eq!(map.command("c"), None, "the old key is free");
    }

    #[test]
    fn stored_maps_that_no_longer_check_fall_back_to_the_defaults() {
        assert_eq!(KeyMap::from_stored(None), KeyMap::default());
        assert_eq!(KeyMap::from_stored(Some("not json")), KeyMap::default());
        let off = serde_json::to_string(&KeyMap { enabled: false, ..KeyMap::default() }).unwrap();
        assert!(!KeyMap::from_stored(Some(&off)).enabled);
        let broken = r#"{"enabled":true,"keys":["c"]}"#;
        assert_eq!(KeyMap::from_stored(Some(broken)), KeyMap::default());
    }
}
