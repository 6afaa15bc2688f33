//! Spec errors: every problem with its span in the TOML, rendered by miette.

use miette::{Diagnostic, LabeledSpan, NamedSource, SourceCode};
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// One problem in a spec: where, which key, what is wrong, and a hint.
#[derive(Debug, Clone)]
pub struct SpecProblem {
    pub span: Range<usize>,
    pub line: usize,
    pub key: String,
    pub message: String,
    pub help: Option<String>,
    src: NamedSource<String>,
}

impl fmt::Display for SpecProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}: `{}`: {}",
            self.src.name(),
            self.line,
            self.key,
            self.message
        )
    }
}

impl std::error::Error for SpecProblem {}

impl Diagnostic for SpecProblem {
    fn help<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        self.help
            .as_ref()
            .map(|h| Box::new(h.clone()) as Box<dyn fmt::Display>)
    }
    fn source_code(&self) -> Option<&dyn SourceCode> {
        Some(&self.src)
    }
    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        let span = self.span.clone();
        Some(Box::new(std::iter::once(LabeledSpan::new_with_span(
            Some(self.key.clone()),
            span,
        ))))
    }
}

/// Why a spec could not be turned into a [`crate::spec::Problem`].
#[derive(Debug)]
pub enum SpecError {
    /// The file (or the map it names) could not be read.
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    /// The bytes are not UTF-8 text.
    NotUtf8 {
        path: PathBuf,
        valid_up_to: usize,
        /// Line (1-based) and column (1-based, in bytes) of the first bad byte.
        line: usize,
        column: usize,
    },
    /// One or more problems, all reported.
    Invalid {
        path: PathBuf,
        problems: Vec<SpecProblem>,
    },
}

impl SpecError {
    pub fn io(path: &Path, error: std::io::Error) -> Self {
        SpecError::Io {
            path: path.to_path_buf(),
            error,
        }
    }
    /// The bytes are not UTF-8 from `valid_up_to` on.
    pub fn not_utf8(path: &Path, bytes: &[u8], valid_up_to: usize) -> Self {
        let before = &bytes[..valid_up_to.min(bytes.len())];
        let line = before.iter().filter(|b| **b == b'\n').count() + 1;
        let column = valid_up_to
            - before
                .iter()
                .rposition(|b| *b == b'\n')
                .map_or(0, |i| i + 1)
            + 1;
        SpecError::NotUtf8 {
            path: path.to_path_buf(),
            valid_up_to,
            line,
            column,
        }
    }
    /// The problems, empty for I/O and encoding errors.
    pub fn problems(&self) -> &[SpecProblem] {
        match self {
            SpecError::Invalid { problems, .. } => problems,
            _ => &[],
        }
    }
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SpecError::Io { path, error } => write!(f, "cannot read {}: {error}", path.display()),
            SpecError::NotUtf8 {
                path,
                valid_up_to,
                line,
                column,
            } => write!(
                f,
                "{}:{line}:{column}: not a TOML text file (invalid UTF-8 at byte {valid_up_to}, line {line}, column {column})",
                path.display()
            ),
            SpecError::Invalid { path, problems } => {
                let n = problems.len();
                write!(
                    f,
                    "invalid spec {}: {n} problem{}",
                    path.display(),
                    if n == 1 { "" } else { "s" }
                )
            }
        }
    }
}

impl std::error::Error for SpecError {}

impl Diagnostic for SpecError {
    fn code<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        Some(Box::new(match self {
            SpecError::Io { .. } => "topocert::spec::io",
            SpecError::NotUtf8 { .. } => "topocert::spec::encoding",
            SpecError::Invalid { .. } => "topocert::spec::invalid",
        }))
    }
    fn related<'a>(&'a self) -> Option<Box<dyn Iterator<Item = &'a dyn Diagnostic> + 'a>> {
        match self {
            SpecError::Invalid { problems, .. } => {
                Some(Box::new(problems.iter().map(|p| p as &dyn Diagnostic)))
            }
            _ => None,
        }
    }
}

/// Collects problems during validation.
pub(crate) struct Problems {
    src: NamedSource<String>,
    text_len: usize,
    line_starts: Vec<usize>,
    pub list: Vec<SpecProblem>,
}

impl Problems {
    pub fn new(path: &Path, text: &str) -> Self {
        let mut line_starts = vec![0];
        for (i, b) in text.bytes().enumerate() {
            if b == b'\n' {
                line_starts.push(i + 1);
            }
        }
        Problems {
            src: NamedSource::new(path.display().to_string(), text.to_string()),
            text_len: text.len(),
            line_starts,
            list: Vec::new(),
        }
    }

    pub fn line_of(&self, offset: usize) -> usize {
        match self.line_starts.binary_search(&offset) {
            Ok(i) => i + 1,
            Err(i) => i,
        }
    }

    pub fn push(
        &mut self,
        span: Range<usize>,
        key: &str,
        message: impl Into<String>,
        help: Option<String>,
    ) {
        let start = span.start.min(self.text_len);
        let end = span.end.clamp(start, self.text_len);
        self.list.push(SpecProblem {
            span: start..end,
            line: self.line_of(start),
            key: key.to_string(),
            message: message.into(),
            help,
            src: self.src.clone(),
        });
    }

    pub fn add(&mut self, span: Range<usize>, key: &str, message: impl Into<String>) {
        self.push(span, key, message, None);
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    pub fn into_error(self, path: &Path) -> SpecError {
        SpecError::Invalid {
            path: path.to_path_buf(),
            problems: self.list,
        }
    }
}
