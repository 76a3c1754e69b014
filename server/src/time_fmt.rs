//! RFC 3339 UTC timestamps, the only time format the API and the database use.

use time::OffsetDateTime;
use time::format_description::well_known::Rfc3339;

/// Now, as RFC 3339 UTC with millisecond precision (`2026-12-14T02:24:38.123Z`).
pub fn now_rfc3339() -> String {
    format_rfc3339(OffsetDateTime::now_utc())
}

/// Always three fraction digits and `Z`, so that timestamps sort as text in their time
/// order (SQLite `ORDER BY started_at`); the well-known RFC 3339 format drops trailing
/// zeros (`…:38Z` would sort after `…:38.5Z`).
pub fn format_rfc3339(t: OffsetDateTime) -> String {
    const FORMAT: &[time::format_description::BorrowedFormatItem<'static>] = time::macros::format_description!(
        "[year]-[month]-[day]T[hour]:[minute]:[second].[subsecond digits:3]Z"
    );
    t.to_offset(time::UtcOffset::UTC)
        .format(FORMAT)
        .unwrap_or_else(|_| String::from("1970-01-01T00:00:00.000Z"))
}

pub fn parse_rfc3339(s: &str) -> Option<OffsetDateTime> {
    OffsetDateTime::parse(s, &Rfc3339).ok()
}

#[cfg(test)]
mod fixed_width_tests {
    use super::*;

    #[test]
    fn timestamps_have_three_fraction_digits_and_sort_as_text() {
        let t = OffsetDateTime::from_unix_timestamp(1_797_000_000).unwrap();
        let whole = format_rfc3339(t);
        let half = format_rfc3339(t + time::Duration::milliseconds(500));
        assert_eq!(whole.len(), "2026-12-14T02:24:38.123Z".len());
        assert!(whole.ends_with(".000Z"), "{whole}");
        assert!(whole < half, "{whole} < {half}");
        assert_eq!(
            parse_rfc3339(&half),
            Some(t + time::Duration::milliseconds(500))
        );
    }
}
