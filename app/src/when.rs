//! Stored timestamps (`2026-12-18T16:44:21.123Z`, SQLite's `strftime` in the migrations) as
//! people read them on the pages: `18 Dec 2026, 16:44 UTC`. The stored text stays the exports'.

const MONTHS: [&str; 12] =
    ["Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec"];

/// `18 Dec 2026, 16:44 UTC` for a stored timestamp; anything else is shown as it is.
pub fn readable(stored: &str) -> String {
    let parse = || -> Option<String> {
        let (date, time) = stored.split_once(['T', ' '])?;
        let mut parts = date.splitn(3, '-');
        let (year, month, day) = (parts.next()?, parts.next()?, parts.next()?);
        let month: usize = month.parse().ok()?;
        let day: u32 = day.parse().ok()?;
        let clock = time.get(..5)?;
        let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
        if year.len() != 4 || !digits(year) || !(1..=31).contains(&day) {
            return None;
        }
        let (hh, mm) = clock.split_once(':')?;
        if !digits(hh) || !digits(mm) {
            return None;
        }
        Some(format!("{day} {} {year}, {clock} UTC", MONTHS.get(month.checked_sub(1)?)?))
    };
    parse().unwrap_or_else(|| stored.to_owned())
}

#[cfg(test)]
mod tests {
    use super::readable;

    #[test]
    fn stored_timestamps_read_as_dates() {
        assert_eq!(readable("2026-12-18T16:44:21.123Z"), "18 Dec 2026, 16:44 UTC");
        assert_eq!(readable("2027-01-02 08:05:00"), "2 Jan 2027, 08:05 UTC");
        assert_eq!(readable("not a time"), "not a time");
        assert_eq!(readable("2026-13-01T00:00:00Z"), "2026-13-01T00:00:00Z");
        assert_eq!(readable(""), "");
    }
}
