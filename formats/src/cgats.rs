//! CGATS.17 text (ANSI CGATS.17-2009) as X-Rite i1Profiler and ArgyllCMS write it, cut into
//! tables: a file-type line (`CGATS.17`, `CTI3`, `SPECT`, …), keyword lines
//! (`ORIGINATOR "…"`, `SPECTRAL_BANDS 36`), `NUMBER_OF_FIELDS n`, the field names between
//! `BEGIN_DATA_FORMAT` and `END_DATA_FORMAT`, `NUMBER_OF_SETS m`, then the `m` data sets between
//! `BEGIN_DATA` and `END_DATA`, one per line. A file may hold several tables, one after another.
//! Only the structure is read here; what the fields mean is [`crate::instrument`]'s work.

use crate::report::ConstraintError;

/// A word of a CGATS line: a bare token or a `"quoted string"` (quotes removed).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Token {
    pub(crate) text: String,
    pub(crate) quoted: bool,
}

/// Splits one line into tokens: whitespace separated, `"…"` strings may hold spaces (a doubled
/// `""` is a quote), `#` outside a string starts a comment.
pub(crate) fn tokens(line: &str) -> Result<Vec<Token>, String> {
    let mut out = Vec::new();
    let mut chars = line.chars().peekable();
    while let Some(&c) = chars.peek() {
        if c.is_whitespace() {
            chars.next();
        } else if c == '#' {
            break;
        } else if c == '"' {
            chars.next();
            let mut text = String::new();
            loop {
                match chars.next() {
                    Some('"') if chars.peek() == Some(&'"') => {
                        chars.next();
                        text.push('"');
                    }
                    Some('"') => break,
                    Some(ch) => text.push(ch),
                    None => return Err("unterminated quoted string".to_string()),
                }
            }
            out.push(Token { text, quoted: true });
        } else {
            let mut text = String::new();
            while let Some(&ch) = chars.peek() {
                if ch.is_whitespace() || ch == '"' {
                    break;
                }
                text.push(ch);
                chars.next();
            }
            out.push(Token {
                text,
                quoted: false,
            });
        }
    }
    Ok(out)
}

/// One table as written: its keywords, fields and data sets, with the lines they are on.
#[derive(Debug, Default)]
pub(crate) struct Table {
    /// The file type on the table's first line (`CGATS.17`, `CTI3`, `SPECT`), or empty.
    pub(crate) kind: String,
    /// `(KEYWORD, value, line)` in order; a value of several words is joined by spaces.
    pub(crate) keywords: Vec<(String, String, usize)>,
    /// Field names in order.
    pub(crate) fields: Vec<String>,
    /// Line of `BEGIN_DATA_FORMAT`.
    pub(crate) format_line: usize,
    /// `(line, values)` of each data set.
    pub(crate) sets: Vec<(usize, Vec<String>)>,
}

impl Table {
    /// A keyword's value and line (the first, case-insensitive).
    pub(crate) fn keyword(&self, key: &str) -> Option<(&str, usize)> {
        self.keywords
            .iter()
            .find(|(k, _, _)| k.eq_ignore_ascii_case(key))
            .map(|(_, v, l)| (v.as_str(), *l))
    }
}

/// The counts a table declares, each with its line: `NUMBER_OF_FIELDS` and `NUMBER_OF_SETS`.
#[derive(Clone, Copy, Default)]
struct Declared {
    fields: Option<(usize, usize)>,
    sets: Option<(usize, usize)>,
}

/// Where a table's reading is.
enum State {
    /// Before the table's first line.
    Start,
    /// Keyword lines.
    Header,
    /// Between `BEGIN_DATA_FORMAT` and `END_DATA_FORMAT`.
    Format,
    /// Between `BEGIN_DATA` (at this line) and `END_DATA`.
    Data(usize),
}

/// Cuts CGATS text into tables, checking the structure: every `BEGIN_DATA_FORMAT` and
/// `BEGIN_DATA` closed, `NUMBER_OF_FIELDS` and `NUMBER_OF_SETS` agreeing with what follows,
/// each data line holding one value per field. Errors name the file and line.
pub(crate) fn tables(text: &str, file: &str) -> Result<Vec<Table>, ConstraintError> {
    let malformed = |line: usize, detail: String| ConstraintError::Malformed {
        file: file.to_string(),
        line,
        detail,
    };
    let mut out = Vec::new();
    let mut table = Table::default();
    let mut state = State::Start;
    let mut counts = Declared::default();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let words = tokens(raw).map_err(|e| malformed(line, e))?;
        let Some(first) = words.first() else {
            continue;
        };
        let head = first.text.to_ascii_uppercase();
        match state {
            State::Start | State::Header => match head.as_str() {
                "BEGIN_DATA_FORMAT" => {
                    table.format_line = line;
                    state = State::Format;
                    format_words(&words[1..], &mut table, &mut state);
                }
                "BEGIN_DATA" => {
                    if table.format_line == 0 {
                        return Err(malformed(
                            line,
                            "BEGIN_DATA before any BEGIN_DATA_FORMAT".to_string(),
                        ));
                    }
                    state = State::Data(line);
                }
                "END_DATA" | "END_DATA_FORMAT" => {
                    return Err(malformed(line, format!("{head} without its BEGIN")));
                }
                "NUMBER_OF_FIELDS" | "NUMBER_OF_SETS" => {
                    let n = words
                        .get(1)
                        .and_then(|w| w.text.parse::<usize>().ok())
                        .ok_or_else(|| malformed(line, format!("{head} needs a whole number")))?;
                    if head == "NUMBER_OF_FIELDS" {
                        counts.fields = Some((n, line));
                    } else {
                        counts.sets = Some((n, line));
                    }
                }
                _ if matches!(state, State::Start) && !first.quoted && words.len() == 1 => {
                    table.kind = first.text.clone();
                    state = State::Header;
                }
                _ => {
                    let value: Vec<&str> = words[1..].iter().map(|w| w.text.as_str()).collect();
                    table
                        .keywords
                        .push((first.text.clone(), value.join(" "), line));
                    state = State::Header;
                }
            },
            State::Format => format_words(&words, &mut table, &mut state),
            State::Data(_) if head == "END_DATA" => {
                close(&mut table, counts, line, &malformed)?;
                out.push(std::mem::take(&mut table));
                counts = Declared::default();
                state = State::Start;
            }
            State::Data(_) => {
                if words.len() != table.fields.len() {
                    return Err(malformed(
                        line,
                        format!(
                            "{} values for the {} fields of BEGIN_DATA_FORMAT (line {})",
                            words.len(),
                            table.fields.len(),
                            table.format_line
                        ),
                    ));
                }
                table
                    .sets
                    .push((line, words.into_iter().map(|w| w.text).collect()));
            }
        }
    }
    let end = text.lines().count();
    match state {
        State::Format => Err(malformed(
            table.format_line,
            "BEGIN_DATA_FORMAT has no END_DATA_FORMAT".to_string(),
        )),
        State::Data(begin) => Err(malformed(
            begin,
            format!("BEGIN_DATA has no END_DATA (the file ends at line {end})"),
        )),
        State::Header if table.format_line == 0 && out.is_empty() => Err(malformed(
            end,
            "no BEGIN_DATA_FORMAT … END_DATA table".to_string(),
        )),
        _ => Ok(out),
    }
}

/// Field names of a `BEGIN_DATA_FORMAT` section, up to `END_DATA_FORMAT`.
fn format_words(words: &[Token], table: &mut Table, state: &mut State) {
    for w in words {
        if w.text.eq_ignore_ascii_case("END_DATA_FORMAT") {
            *state = State::Header;
            return;
        }
        table.fields.push(w.text.clone());
    }
}

/// Checks a finished table against its declared counts.
fn close(
    table: &mut Table,
    Declared { fields, sets }: Declared,
    end_line: usize,
    malformed: &dyn Fn(usize, String) -> ConstraintError,
) -> Result<(), ConstraintError> {
    if let Some((n, line)) = fields.filter(|&(n, _)| n != table.fields.len()) {
        return Err(malformed(
            line,
            format!(
                "NUMBER_OF_FIELDS {n}, but BEGIN_DATA_FORMAT (line {}) names {} fields",
                table.format_line,
                table.fields.len()
            ),
        ));
    }
    if let Some((m, line)) = sets.filter(|&(m, _)| m != table.sets.len()) {
        return Err(malformed(
            line,
            format!(
                "NUMBER_OF_SETS {m}, but {} data lines precede END_DATA (line {end_line})",
                table.sets.len()
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_split_on_spaces_and_keep_quoted_strings_whole() {
        let t = tokens(r#"ORIGINATOR "i1Profiler ""3"" " 12 # a comment"#).unwrap();
        let texts: Vec<&str> = t.iter().map(|t| t.text.as_str()).collect();
        assert_eq!(texts, ["ORIGINATOR", "i1Profiler \"3\" ", "12"]);
        assert!(t[1].quoted && !t[2].quoted);
        assert!(tokens(r#"A "open"#).is_err());
    }

    #[test]
    fn tables_follow_one_another_and_fields_may_span_lines() {
        let text =
            "CTI3\nKEYWORD \"X\"\nNUMBER_OF_FIELDS 3\nBEGIN_DATA_FORMAT\nA B\nC END_DATA_FORMAT\n\
                    NUMBER_OF_SETS 1\nBEGIN_DATA\n1 2 3\nEND_DATA\n\nCAL\nBEGIN_DATA_FORMAT\nD\n\
                    END_DATA_FORMAT\nBEGIN_DATA\n4\n5\nEND_DATA\n";
        let t = tables(text, "f").unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!((t[0].kind.as_str(), t[1].kind.as_str()), ("CTI3", "CAL"));
        assert_eq!(t[0].fields, ["A", "B", "C"]);
        assert_eq!(t[0].sets, [(9, vec!["1".into(), "2".into(), "3".into()])]);
        assert_eq!(t[0].keyword("keyword"), Some(("X", 2)));
        assert_eq!(t[1].sets.len(), 2);
    }

    #[test]
    fn broken_structure_names_the_line() {
        let e = |text: &str| tables(text, "f.ti3").unwrap_err().to_string();
        let head = "CGATS.17\nNUMBER_OF_FIELDS 2\nBEGIN_DATA_FORMAT\nA B\nEND_DATA_FORMAT\n";
        assert_eq!(
            e(&format!("{head}BEGIN_DATA\n1 2\n")),
            "f.ti3, line 6: BEGIN_DATA has no END_DATA (the file ends at line 7)"
        );
        assert_eq!(
            e(&format!("{head}BEGIN_DATA\n1 2 3\nEND_DATA\n")),
            "f.ti3, line 7: 3 values for the 2 fields of BEGIN_DATA_FORMAT (line 3)"
        );
        assert!(e("CGATS.17\nNUMBER_OF_FIELDS 3\nBEGIN_DATA_FORMAT\nA B\nEND_DATA_FORMAT\nBEGIN_DATA\n1 2\nEND_DATA\n")
            .starts_with("f.ti3, line 2: NUMBER_OF_FIELDS 3, but"));
        assert!(e(&format!(
            "{head}NUMBER_OF_SETS 2\nBEGIN_DATA\n1 2\nEND_DATA\n"
        ))
        .starts_with("f.ti3, line 6: NUMBER_OF_SETS 2, but 1 data lines"));
        assert!(e("CGATS.17\nBEGIN_DATA_FORMAT\nA\n").contains("line 2: BEGIN_DATA_FORMAT has no"));
        assert!(e("CGATS.17\nBEGIN_DATA\n").contains("line 2: BEGIN_DATA before any"));
    }
}
