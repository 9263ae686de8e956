//! Lexer and s-expression reader for PDDL text.
//!
//! PDDL is case-insensitive: symbols are lower-cased here. `;` starts a comment to the end of the
//! line. Numbers are decimals (`0.5`, `-3`, `.25`, `1e-3`) or fractions (`1/3`), as PPDDL 1.0
//! (Younes & Littman 2004, §2.2) allows rational probabilities.

use crate::diag::{Diagnostic, Source, Span};

/// One token.
#[derive(Clone, PartialEq, Debug)]
pub enum Tok {
    /// `(`
    Open,
    /// `)`
    Close,
    /// A symbol (name, `?variable`, `:keyword`, `-`), lower-cased.
    Sym(String),
    /// A number.
    Num(f64),
}

/// A token with its byte span.
#[derive(Clone, PartialEq, Debug)]
pub struct Token {
    /// The token.
    pub tok: Tok,
    /// Where it is.
    pub span: Span,
}

/// Parses a number token: optional sign, digits with optional fraction and exponent, or `a/b`
/// with integer `a` and `b`. Anything else (including `inf`, `nan`) is not a number.
fn parse_number(s: &str) -> Option<f64> {
    if let Some((a, b)) = s.split_once('/') {
        let a = parse_decimal(a)?;
        let b = parse_decimal(b)?;
        return Some(a / b);
    }
    parse_decimal(s)
}

fn parse_decimal(s: &str) -> Option<f64> {
    let b = s.as_bytes();
    let mut i = 0;
    if i < b.len() && (b[i] == b'-' || b[i] == b'+') {
        i += 1;
    }
    let mut digits = 0;
    while i < b.len() && b[i].is_ascii_digit() {
        i += 1;
        digits += 1;
    }
    if i < b.len() && b[i] == b'.' {
        i += 1;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
            digits += 1;
        }
    }
    if digits == 0 {
        return None;
    }
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        i += 1;
        if i < b.len() && (b[i] == b'-' || b[i] == b'+') {
            i += 1;
        }
        let mut ed = 0;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
            ed += 1;
        }
        if ed == 0 {
            return None;
        }
    }
    if i != b.len() {
        return None;
    }
    s.parse::<f64>().ok()
}

/// Splits `src` into tokens.
pub fn tokenize(src: &Source) -> Result<Vec<Token>, Diagnostic> {
    let text = src.text.as_str();
    let bytes = text.as_bytes();
    let mut out = Vec::with_capacity(text.len() / 4);
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        match c {
            b'(' => {
                out.push(Token {
                    tok: Tok::Open,
                    span: Span::new(i, i + 1),
                });
                i += 1;
            }
            b')' => {
                out.push(Token {
                    tok: Tok::Close,
                    span: Span::new(i, i + 1),
                });
                i += 1;
            }
            b';' => {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            c if c.is_ascii_whitespace() => i += 1,
            _ => {
                let start = i;
                while i < bytes.len() {
                    let c = bytes[i];
                    if c == b'(' || c == b')' || c == b';' || c.is_ascii_whitespace() {
                        break;
                    }
                    i += 1;
                }
                // Token boundaries are ASCII bytes, so `start..i` is on char boundaries.
                let word = &text[start..i];
                let span = Span::new(start, i);
                if let Some(ch) = word.chars().find(|ch| !is_symbol_char(*ch)) {
                    return Err(src.diag(span, format!("unexpected character {ch:?} in `{word}`")));
                }
                let tok = match parse_number(word) {
                    Some(v) if v.is_finite() => Tok::Num(v),
                    Some(_) => return Err(src.diag(span, format!("number `{word}` is not finite"))),
                    None => {
                        if word.starts_with(|c: char| c.is_ascii_digit() || c == '.')
                            && word.contains('/')
                        {
                            return Err(src.diag(span, format!("malformed fraction `{word}`")));
                        }
                        Tok::Sym(word.to_ascii_lowercase())
                    }
                };
                out.push(Token { tok, span });
            }
        }
    }
    Ok(out)
}

fn is_symbol_char(c: char) -> bool {
    c.is_ascii_alphanumeric()
        || matches!(
            c,
            '-' | '_'
                | '?'
                | ':'
                | '.'
                | '/'
                | '='
                | '<'
                | '>'
                | '+'
                | '*'
                | '!'
                | '@'
                | '#'
                | '$'
                | '%'
                | '&'
                | '^'
                | '~'
                | '['
                | ']'
                | '{'
                | '}'
                | '|'
                | '\''
                | '"'
                | ','
        )
}

/// An s-expression: a list, a symbol or a number, with its span.
#[derive(Clone, PartialEq, Debug)]
pub enum Sexp {
    /// `( ... )` with the span from `(` to `)` inclusive.
    List(Vec<Sexp>, Span),
    /// A lower-cased symbol.
    Sym(String, Span),
    /// A number.
    Num(f64, Span),
}

impl Sexp {
    /// The span of this expression.
    pub fn span(&self) -> Span {
        match self {
            Sexp::List(_, s) | Sexp::Sym(_, s) | Sexp::Num(_, s) => *s,
        }
    }

    /// Structural equality ignoring spans (used to accept a domain defined twice identically).
    pub fn same_as(&self, other: &Sexp) -> bool {
        match (self, other) {
            (Sexp::List(a, _), Sexp::List(b, _)) => {
                a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.same_as(y))
            }
            (Sexp::Sym(a, _), Sexp::Sym(b, _)) => a == b,
            (Sexp::Num(a, _), Sexp::Num(b, _)) => a == b,
            _ => false,
        }
    }
}

/// Lists may nest at most this deep (deeper input is rejected, not a stack overflow).
pub const MAX_DEPTH: usize = 256;

/// Reads all top-level s-expressions of `src`. Unbalanced parentheses are diagnosed at the
/// unmatched `(` (the innermost one still open at end of input) or at the stray `)`.
pub fn read_sexps(src: &Source) -> Result<Vec<Sexp>, Diagnostic> {
    let toks = tokenize(src)?;
    // Open lists: items, offset, line of the `(` and the indentation of that line.
    let mut stack: Vec<(Vec<Sexp>, usize, usize, usize)> = Vec::new();
    let mut top: Vec<Sexp> = Vec::new();
    // Indentation heuristic for a missing `)`: the first list (below top level) still open when a
    // later line starts no deeper than the line where the list was opened.
    let mut suspect: Option<usize> = None;
    let mut prev_line = 0;
    let mut indent = 0;
    // Tokens come in order: track the (1-based) line with a cursor into the line table.
    let mut line = 1;
    for t in toks {
        while src
            .line_starts
            .get(line)
            .is_some_and(|&s| s <= t.span.start)
        {
            line += 1;
        }
        if line != prev_line {
            prev_line = line;
            indent = src.visual_col(t.span.start);
            if t.tok != Tok::Close
                && suspect.is_none()
                && stack.len() >= 2
                && let Some(&(_, start, open_line, open_indent)) = stack.last()
                && open_line < line
                && indent <= open_indent
            {
                suspect = Some(start);
            }
        }
        let vcol = indent;
        let item = match t.tok {
            Tok::Open => {
                if stack.len() >= MAX_DEPTH {
                    return Err(src.diag(
                        t.span,
                        format!("parentheses nested deeper than {MAX_DEPTH} levels"),
                    ));
                }
                stack.push((Vec::new(), t.span.start, line, vcol));
                continue;
            }
            Tok::Close => match stack.pop() {
                Some((items, start, _, _)) => Sexp::List(items, Span::new(start, t.span.end)),
                None => {
                    let is_define = |s: &&Sexp| {
                        matches!(s, Sexp::List(items, _)
                            if matches!(items.first(), Some(Sexp::Sym(h, _)) if h == "define"))
                    };
                    let hint = match top.iter().rev().find(is_define).or(top.last()) {
                        Some(prev @ Sexp::List(..)) => {
                            let (l, c) = src.line_col(prev.span().start);
                            let (el, ec) = src.line_col(prev.span().end.saturating_sub(1));
                            format!(
                                " (the form opened at {l}:{c} was already closed at {el}:{ec}; \
                                 an extra `)` may be before that)"
                            )
                        }
                        _ => String::new(),
                    };
                    return Err(src.diag(
                        t.span,
                        format!("unbalanced parentheses: unmatched `)`{hint}"),
                    ));
                }
            },
            Tok::Sym(s) => Sexp::Sym(s, t.span),
            Tok::Num(v) => Sexp::Num(v, t.span),
        };
        match stack.last_mut() {
            Some((items, ..)) => items.push(item),
            None => top.push(item),
        }
    }
    if let Some(&(_, start, _, _)) = stack.last() {
        let n = stack.len();
        return Err(match suspect {
            Some(at) => src.diag(
                Span::new(at, at + 1),
                format!(
                    "unbalanced parentheses: this `(` is probably never closed (the next line is \
                     not indented deeper); {n} `(` still open at end of file"
                ),
            ),
            None => src.diag(
                Span::new(start, start + 1),
                format!(
                    "unbalanced parentheses: `(` is never closed ({n} still open at end of file)"
                ),
            ),
        });
    }
    Ok(top)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toks(s: &str) -> Vec<Tok> {
        tokenize(&Source::new("t", s))
            .unwrap()
            .into_iter()
            .map(|t| t.tok)
            .collect()
    }

    #[test]
    fn numbers_symbols_comments() {
        assert_eq!(
            toks("(Move-Car ?X 0.5 1/4 -2 - ; comment (\n.5 inf l-1-1)"),
            vec![
                Tok::Open,
                Tok::Sym("move-car".into()),
                Tok::Sym("?x".into()),
                Tok::Num(0.5),
                Tok::Num(0.25),
                Tok::Num(-2.0),
                Tok::Sym("-".into()),
                Tok::Num(0.5),
                Tok::Sym("inf".into()),
                Tok::Sym("l-1-1".into()),
                Tok::Close
            ]
        );
    }

    #[test]
    fn spans() {
        let t = tokenize(&Source::new("t", "  (ab  12)")).unwrap();
        assert_eq!(t[1].span, Span::new(3, 5));
        assert_eq!(t[2].span, Span::new(7, 9));
    }

    #[test]
    fn bad_fraction_and_division_by_zero() {
        let e = tokenize(&Source::new("t", "(p 1/0)")).unwrap_err();
        assert!(e.message.contains("not finite"), "{e}");
        let e = tokenize(&Source::new("t", "(p 1/x)")).unwrap_err();
        assert!(e.message.contains("fraction"), "{e}");
    }

    #[test]
    fn unbalanced() {
        let e = read_sexps(&Source::new("t", "(a (b)\n (c")).unwrap_err();
        assert_eq!((e.line, e.col), (2, 2));
        let e = read_sexps(&Source::new("t", "(a))")).unwrap_err();
        assert_eq!((e.line, e.col), (1, 4));
    }
}
