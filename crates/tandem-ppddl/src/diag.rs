//! Source files, byte spans and diagnostics (`file:line:col: error: message` with a caret line).

use std::fmt;
use std::sync::Arc;

/// A half-open byte range `start..end` into a source text.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug, Default)]
pub struct Span {
    /// First byte.
    pub start: usize,
    /// One past the last byte.
    pub end: usize,
}

impl Span {
    /// The span `start..end`.
    pub fn new(start: usize, end: usize) -> Self {
        Span { start, end }
    }

    /// The smallest span covering `self` and `other`.
    pub fn to(self, other: Span) -> Span {
        Span {
            start: self.start.min(other.start),
            end: self.end.max(other.end),
        }
    }
}

/// A named source text with its line table, shared by the AST nodes parsed from it.
#[derive(Debug)]
pub struct Source {
    /// File name as given by the caller (shown in diagnostics).
    pub name: String,
    /// The full text.
    pub text: String,
    /// Byte offset of the start of each line.
    pub(crate) line_starts: Vec<usize>,
}

impl Source {
    /// Wraps `text` named `name`, computing the line table.
    pub fn new(name: &str, text: &str) -> Arc<Source> {
        let mut line_starts = vec![0];
        line_starts.extend(
            text.bytes()
                .enumerate()
                .filter(|&(_, b)| b == b'\n')
                .map(|(i, _)| i + 1),
        );
        Arc::new(Source {
            name: name.to_string(),
            text: text.to_string(),
            line_starts,
        })
    }

    /// 1-based line and column (in characters) of byte offset `offset` (clamped to the text).
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let line = match self.line_starts.binary_search(&offset) {
            Ok(l) => l,
            Err(l) => l - 1,
        };
        let start = self.line_starts[line];
        let col = self
            .text
            .get(start..offset)
            .map(|s| s.chars().count())
            .unwrap_or(offset - start);
        (line + 1, col + 1)
    }

    /// 1-based visual column of byte offset `offset`, tabs advancing to the next multiple of 8
    /// (used to compare indentation).
    pub fn visual_col(&self, offset: usize) -> usize {
        let (line, _) = self.line_col(offset);
        let start = self.line_starts[line - 1];
        let mut col = 0;
        for c in self
            .text
            .get(start..offset.min(self.text.len()))
            .unwrap_or("")
            .chars()
        {
            col = if c == '\t' {
                (col / 8 + 1) * 8
            } else {
                col + 1
            };
        }
        col + 1
    }

    /// The text of 1-based line `line`, without its line terminator.
    pub fn line_text(&self, line: usize) -> &str {
        let Some(&start) = self.line_starts.get(line.saturating_sub(1)) else {
            return "";
        };
        let end = self
            .line_starts
            .get(line)
            .copied()
            .unwrap_or(self.text.len());
        self.text
            .get(start..end)
            .unwrap_or("")
            .trim_end_matches(['\n', '\r'])
    }

    /// A diagnostic located at `span` of this source.
    pub fn diag(&self, span: Span, message: impl Into<String>) -> Diagnostic {
        let (line, col) = self.line_col(span.start);
        let line_text = self.line_text(line).to_string();
        // Caret length: the span's characters on its first line, at least one.
        let start = span.start.min(self.text.len());
        let end = span.end.clamp(start, self.text.len());
        let on_line = self
            .text
            .get(start..end)
            .map(|s| s.split('\n').next().unwrap_or("").chars().count())
            .unwrap_or(1);
        Diagnostic {
            file: self.name.clone(),
            line,
            col,
            span,
            message: message.into(),
            source_line: line_text,
            width: on_line.max(1),
        }
    }
}

/// An error in a PPDDL input, located in its file. `Display` gives
/// `file:line:col: error: message`, then the source line and a caret (`^~~~`) under the span.
#[derive(Clone, PartialEq, Eq, Debug)]
pub struct Diagnostic {
    /// File name.
    pub file: String,
    /// 1-based line of the span's start.
    pub line: usize,
    /// 1-based column (in characters) of the span's start.
    pub col: usize,
    /// Byte span in the file.
    pub span: Span,
    /// What is wrong.
    pub message: String,
    /// The source line holding the span's start (for the caret display).
    pub source_line: String,
    /// Width of the caret underline in characters (at least 1).
    pub width: usize,
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{}:{}:{}: error: {}",
            self.file, self.line, self.col, self.message
        )?;
        let gutter = self.line.to_string();
        let pad = " ".repeat(gutter.len());
        // Tabs in the prefix are kept so that the caret lines up under the source text.
        let prefix: String = self
            .source_line
            .chars()
            .take(self.col.saturating_sub(1))
            .map(|c| if c == '\t' { '\t' } else { ' ' })
            .collect();
        let avail = self
            .source_line
            .chars()
            .count()
            .saturating_sub(self.col - 1)
            .max(1);
        let w = self.width.min(avail).max(1);
        writeln!(f, "{gutter} | {}", self.source_line)?;
        write!(f, "{pad} | {prefix}^{}", "~".repeat(w - 1))
    }
}

impl std::error::Error for Diagnostic {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_and_caret() {
        let s = Source::new("f.pddl", "(a\n  (bcd e)\n)");
        assert_eq!(s.line_col(0), (1, 1));
        assert_eq!(s.line_col(3), (2, 1));
        assert_eq!(s.line_col(6), (2, 4));
        let d = s.diag(Span::new(6, 9), "bad");
        assert_eq!((d.line, d.col), (2, 4));
        let text = d.to_string();
        assert!(text.starts_with("f.pddl:2:4: error: bad\n"), "{text}");
        assert!(text.ends_with("  |    ^~~"), "{text:?}");
        // End of file and empty spans still give one caret.
        let d = s.diag(Span::new(100, 100), "eof");
        assert_eq!((d.line, d.col), (3, 2));
        assert!(d.to_string().ends_with('^'));
    }
}
