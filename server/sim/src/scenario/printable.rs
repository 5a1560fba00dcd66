//! Names that come back in replies and logs hold only characters that print as themselves:
//! no control characters (NUL, newline, escape, ...), which would cut or forge a log line or
//! drive a terminal, and no Unicode bidirectional controls, which would make a line read
//! otherwise than it is.

/// The first character of `text` that a name may not hold: its position (in characters) and
/// what it is, e.g. `U+001B (escape)`.
pub fn first_unprintable(text: &str) -> Option<(usize, String)> {
    text.chars().enumerate().find_map(|(i, c)| kind(c).map(|what| (i, format!("U+{:04X} ({what})", u32::from(c)))))
}

fn kind(c: char) -> Option<&'static str> {
    Some(match c {
        '\0' => "NUL",
        '\n' => "newline",
        '\r' => "carriage return",
        '\t' => "tab",
        '\u{1b}' => "escape",
        '\u{7f}' => "delete",
        '\u{061c}' | '\u{200e}' | '\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}' => {
            "a bidirectional control"
        }
        c if c.is_control() => "a control character",
        _ => return None,
    })
}

/// The check of a name key: `Err((value as escaped, what is allowed))`.
pub(crate) fn check_name(text: &str) -> Result<(), (String, String)> {
    match first_unprintable(text) {
        None => Ok(()),
        Some((i, what)) => Err((
            format!("{text:?}"),
            format!(
                "character {i} is {what}; a name holds no control or bidirectional characters \
                 (it comes back in replies and logs)"
            ),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_and_bidi_characters_are_named() {
        for (text, what) in [
            ("a\0b", "U+0000 (NUL)"),
            ("a\nb", "U+000A (newline)"),
            ("a\u{1b}[31m", "U+001B (escape)"),
            ("abc\u{202e}cba", "U+202E (a bidirectional control)"),
            ("x\u{2067}", "U+2067 (a bidirectional control)"),
            ("\u{85}", "U+0085 (a control character)"),
        ] {
            assert_eq!(first_unprintable(text).map(|(_, w)| w), Some(what.to_string()), "{text:?}");
        }
        for ok in ["circle", "Kreis mit Wind", "円", "a-b_c.d (2)"] {
            assert_eq!(first_unprintable(ok), None, "{ok}");
        }
    }
}
