//! User-given names (scene names, case and family ids, model names) where they reach a file
//! system path or a line of a file format. Every such name goes through one of the two functions
//! here, so that no name can leave the output directory or break a file's layout. Also the
//! list of accepted words in a message ([`accepted_list`]), which must never read "(accepted: )".

/// `name` as one path component that stays inside the directory it is joined to: ASCII letters,
/// digits, `-`, `_` and `.` are kept, every other character (a `/`, a `\`, a NUL, a newline, a
/// space, any non-ASCII character) becomes `-`; a name that is empty or only dots (`.`, `..`)
/// becomes `_` followed by it, and a leading dot is replaced, so that the result is never hidden,
/// never a parent reference and never absolute.
pub fn path_component(name: &str) -> String {
    let mut out: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '-'
            }
        })
        .collect();
    if out.starts_with('.') {
        out.replace_range(0..1, "_");
    }
    if out.is_empty() {
        out.push('_');
    }
    // Long names stay below the usual 255-byte file name limit (ASCII only by now).
    out.truncate(200);
    out
}

/// `text` as a single line of a file format (a VTK header, a CSV cell, a chart title): control
/// characters (newline, carriage return, tab, NUL, ...) become a space.
pub fn one_line(text: &str) -> String {
    text.chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect()
}

/// The words a field accepts, for a message: "a, b, c", or what an empty list means.
pub fn accepted_list(words: &[&str]) -> String {
    if words.is_empty() {
        "none: it takes no settings".into()
    } else {
        words.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::{Component, Path};

    #[test]
    fn no_component_leaves_its_directory() {
        for bad in [
            "x/../../NAME",
            "..",
            ".",
            "",
            "/etc/passwd",
            "a\\b",
            "a\nb",
            "\0",
            ".hidden",
            "C:evil",
        ] {
            let c = path_component(bad);
            let joined = Path::new("out").join(&c);
            let comps: Vec<Component> = joined.components().collect();
            assert_eq!(comps.len(), 2, "{bad:?} -> {c:?}");
            assert!(matches!(comps[1], Component::Normal(_)), "{bad:?} -> {c:?}");
            assert!(!c.starts_with('.'), "{bad:?} -> {c:?}");
        }
        assert_eq!(path_component("paper_central-1.5"), "paper_central-1.5");
    }

    #[test]
    fn one_line_has_no_line_break() {
        assert_eq!(one_line("beam\nPOINTS 3 double\r"), "beam POINTS 3 double ");
    }
}
