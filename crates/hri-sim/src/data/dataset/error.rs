//! What can be wrong with a data set, each error naming the file, line and column.

use std::path::PathBuf;

use hri_common::ConfigError;

/// Everything that can be wrong with a data set on disk or in memory.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// The file could not be read or written.
    #[error("{}: {source}", .path.display())]
    Io {
        /// File or directory concerned.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The manifest is not valid TOML or does not have the manifest's fields.
    #[error("{}: malformed manifest: {message}", .path.display())]
    ManifestParse {
        /// The manifest file.
        path: PathBuf,
        /// The parser's message, with line and column.
        message: String,
    },
    /// The manifest parses but a value is out of range or inconsistent: the key
    /// (`rate_hz`, `sequences[1].label`), its value and the rule.
    #[error("{}: invalid manifest: {source}", .path.display())]
    ManifestValue {
        /// The manifest file.
        path: PathBuf,
        /// The key, its value and the rule it breaks.
        source: ConfigError,
    },
    /// The manifest lists a sequence file that does not exist.
    #[error("{}: lists sequence file '{file}', which does not exist ({})", .manifest.display(), .missing.display())]
    MissingFile {
        /// The manifest file.
        manifest: PathBuf,
        /// The file name as written in the manifest.
        file: String,
        /// The path that was looked for.
        missing: PathBuf,
    },
    /// A sequence file has no content at all.
    #[error("{}: empty file (expected a header row of joint names)", .path.display())]
    EmptyFile {
        /// The CSV file.
        path: PathBuf,
    },
    /// A sequence file has a header but no data rows.
    #[error("{}: header only, no data rows", .path.display())]
    NoRows {
        /// The CSV file.
        path: PathBuf,
    },
    /// The header lacks joints that the manifest lists.
    #[error("{}: line 1: missing joint column(s): {}", .path.display(), .missing.join(", "))]
    MissingColumns {
        /// The CSV file.
        path: PathBuf,
        /// Joint names absent from the header.
        missing: Vec<String>,
    },
    /// The header has a column that is not one of the manifest's joints.
    #[error("{}: line 1, column {column}: unknown joint column '{name}' (not in the manifest's joints)", .path.display())]
    UnknownColumn {
        /// The CSV file.
        path: PathBuf,
        /// 1-based column.
        column: usize,
        /// The header text.
        name: String,
    },
    /// The header names a joint twice.
    #[error("{}: line 1, column {column}: joint column '{name}' appears twice", .path.display())]
    DuplicateColumn {
        /// The CSV file.
        path: PathBuf,
        /// 1-based column of the second occurrence.
        column: usize,
        /// The joint name.
        name: String,
    },
    /// A data row has the wrong number of fields.
    #[error("{}: line {line}: {found} field(s), expected {expected} (one per header column)", .path.display())]
    ColumnCount {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// Number of header columns.
        expected: usize,
        /// Number of fields found.
        found: usize,
    },
    /// A field is not a number.
    #[error("{}: line {line}, column {column} ({joint}): '{text}' is not a number", .path.display())]
    NotANumber {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// 1-based column.
        column: usize,
        /// The column's joint name.
        joint: String,
        /// The field's text.
        text: String,
    },
    /// A field is NaN or infinite.
    #[error("{}: line {line}, column {column} ({joint}): '{text}' is not finite", .path.display())]
    NonFinite {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// 1-based column.
        column: usize,
        /// The column's joint name.
        joint: String,
        /// The field's text.
        text: String,
    },
    /// An angle lies outside its joint's limits.
    #[error("{}: line {line}, column {column} ({joint}): {value} rad ({:.2} deg) is outside the joint limits [{min}, {max}] rad ([{:.1}, {:.1}] deg)",
        .path.display(), .value.to_degrees(), .min.to_degrees(), .max.to_degrees())]
    OutOfLimits {
        /// The CSV file (or the sequence's file name for an in-memory data set).
        path: PathBuf,
        /// 1-based line (the header is line 1, step 0 is line 2).
        line: u64,
        /// 1-based column.
        column: usize,
        /// The column's joint name.
        joint: String,
        /// The angle, rad.
        value: f64,
        /// Lower limit, rad.
        min: f64,
        /// Upper limit, rad.
        max: f64,
    },
    /// The last line of a file is not a data row.
    #[error("{}: line {line}: trailing garbage after the last data row: '{text}' ({reason})", .path.display())]
    TrailingGarbage {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// The line's text (fields re-joined with commas).
        text: String,
        /// Why it is not a data row.
        reason: String,
    },
    /// The CSV reader failed (for example invalid UTF-8 or an unclosed quote).
    #[error("{}: line {line}: {message}", .path.display())]
    Csv {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line, 0 if unknown.
        line: u64,
        /// The reader's message.
        message: String,
    },
    /// Sequences of one data set differ in length.
    #[error("{}: {steps} steps, but {} has {expected} (all sequences must have the same length)", .path.display(), .reference.display())]
    UnequalLength {
        /// The sequence file that differs.
        path: PathBuf,
        /// Its number of steps.
        steps: usize,
        /// The first sequence's file.
        reference: PathBuf,
        /// The first sequence's number of steps.
        expected: usize,
    },
    /// The sequences are shorter than [`super::MIN_STEPS`].
    #[error("{}: {steps} step(s); a sequence needs at least {min} steps", .path.display())]
    TooShort {
        /// The first sequence's file.
        path: PathBuf,
        /// Its number of steps.
        steps: usize,
        /// [`super::MIN_STEPS`].
        min: usize,
    },
    /// A file is too large to read within the memory limit ([`crate::io::memory`]).
    #[error("{}: {source}", .path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// The estimate and the limit.
        source: crate::io::memory::MemoryError,
    },
    /// An in-memory data set is inconsistent (checked before writing).
    #[error("{}: {reason}", .path.display())]
    Invalid {
        /// The sequence file or data set concerned.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}
