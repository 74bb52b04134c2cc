//! Spreadsheet formula neutralisation for every CSV the project writes (OWASP's "CSV
//! injection"): a cell that a spreadsheet would run as a formula — one starting with `=`, `+`,
//! `-`, `@`, a tab or a carriage return — is written with a leading `'`, which spreadsheets
//! show as text. A cell that already starts with `'` gets one more, so the mapping is
//! reversible: [`restore`] removes exactly one leading `'` from any cell that has one, and
//! `restore(neutralise(x)) == x` for every string (tested). Readers of our own exports
//! (`shopkeeper stats --labels`) call [`restore`], so a file read back is the file written.

use std::borrow::Cow;

/// Whether a spreadsheet could read `cell` as a formula (or it starts with our escape).
fn needs_quote(cell: &str) -> bool {
    matches!(cell.as_bytes().first(), Some(b'=' | b'+' | b'-' | b'@' | b'\t' | b'\r' | b'\''))
}

/// `cell` as it is written to a CSV file.
pub fn neutralise(cell: &str) -> Cow<'_, str> {
    if needs_quote(cell) { Cow::Owned(format!("'{cell}")) } else { Cow::Borrowed(cell) }
}

/// A cell of one of our CSV files as it was before [`neutralise`].
pub fn restore(cell: &str) -> &str {
    cell.strip_prefix('\'').unwrap_or(cell)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn formulas_are_quoted_and_plain_text_is_not() {
        for (cell, written) in [
            ("=HYPERLINK(\"http://x\",\"y\")", "'=HYPERLINK(\"http://x\",\"y\")"),
            ("+cmd|' /C calc'!A0", "'+cmd|' /C calc'!A0"),
            ("-2+3", "'-2+3"),
            ("@SUM(A1)", "'@SUM(A1)"),
            ("\tx", "'\tx"),
            ("\rx", "'\rx"),
            ("'quoted", "''quoted"),
            ("fine = ok", "fine = ok"),
            ("", ""),
            ("42", "42"),
        ] {
            assert_eq!(neutralise(cell), written, "{cell:?}");
            assert_eq!(restore(&neutralise(cell)), cell, "{cell:?}");
        }
    }

    proptest! {
        #[test]
        fn restore_undoes_neutralise(cell in ".*") {
            let written = neutralise(&cell);
            prop_assert_eq!(restore(&written), cell.as_str());
            let first = written.as_bytes().first();
            prop_assert!(!matches!(first, Some(b'=' | b'+' | b'-' | b'@' | b'\t' | b'\r')));
        }
    }
}
