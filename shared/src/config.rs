//! TOML configuration loading: strict (unknown keys rejected by `#[serde(deny_unknown_fields)]`
//! on every raw type), raw → validated, and errors that name the file, the key and the reason.
//!
//! Every configuration type of heliwind is loaded in two stages: a *raw* serde type that mirrors
//! the file, then a validation that turns it into the type the code uses. [`load_toml`] and
//! [`parse_toml`] do the first stage and report where in the file a problem is; validation
//! reports its findings with [`ConfigError::invalid`].

use std::path::Path;

use serde::de::DeserializeOwned;

/// A configuration file that could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read. The OS error is part of the message (not a `source`), so a
    /// report of the whole chain says it once.
    #[error("{file}: cannot read: {error}")]
    Io {
        /// The file.
        file: String,
        /// Why.
        error: std::io::Error,
    },
    /// The file is larger than any configuration heliwind reads.
    #[error(
        "{file}: the file is {bytes} bytes; a configuration file may have at most {limit} bytes (1 MiB)"
    )]
    TooLarge {
        /// The file.
        file: String,
        /// Its size, bytes.
        bytes: u64,
        /// The limit, bytes.
        limit: u64,
    },
    /// The file is not valid TOML.
    #[error("{file}:{line}:{column}: TOML syntax error: {reason}")]
    Syntax {
        /// The file.
        file: String,
        /// Line of the problem, from 1.
        line: usize,
        /// Column of the problem (characters), from 1.
        column: usize,
        /// What the TOML parser says.
        reason: String,
    },
    /// The file does not match the expected keys and types.
    #[error("{file}: key `{key}`: {reason}")]
    Parse {
        /// The file.
        file: String,
        /// The dotted key path where the problem is (`.` for the top level).
        key: String,
        /// What is wrong, as the TOML parser says it.
        reason: String,
    },
    /// The file parsed but a value is not acceptable.
    #[error("{file}: key `{key}`: {reason}")]
    Invalid {
        /// The file.
        file: String,
        /// The dotted key path.
        key: String,
        /// What is wrong.
        reason: String,
    },
}

impl ConfigError {
    /// A validation failure of `key` in `file`.
    pub fn invalid(file: &str, key: impl Into<String>, reason: impl Into<String>) -> Self {
        ConfigError::Invalid {
            file: file.to_owned(),
            key: key.into(),
            reason: reason.into(),
        }
    }

    /// The same error, for a configuration that is the table `table` of the file `file` (a
    /// pipeline configuration split into one file per service): the file is the user's, the
    /// key is the full dotted path in it.
    pub fn within_table(self, file: &str, table: &str) -> Self {
        let full = |key: String| {
            if key == "." {
                table.to_owned()
            } else {
                format!("{table}.{key}")
            }
        };
        match self {
            ConfigError::Parse { key, reason, .. } => ConfigError::Parse {
                file: file.to_owned(),
                key: full(key),
                reason,
            },
            ConfigError::Invalid { key, reason, .. } => ConfigError::Invalid {
                file: file.to_owned(),
                key: full(key),
                reason,
            },
            other => other,
        }
    }

    /// The key this error is about.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::Io { .. } | ConfigError::TooLarge { .. } | ConfigError::Syntax { .. } => {
                None
            }
            ConfigError::Parse { key, .. } | ConfigError::Invalid { key, .. } => Some(key),
        }
    }
}

/// Largest configuration or vehicle file heliwind reads, bytes (1 MiB): the shipped files are
/// a few KiB, and a bound keeps a wrong path (a log, a device) from being read into memory.
pub const MAX_FILE_BYTES: u64 = 1024 * 1024;

/// Line and column (both from 1, the column in characters) of byte `offset` of `text`.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[line_start..].chars().count() + 1)
}

/// Parses TOML `text` into a document; a syntax error gives the line and column.
pub fn parse_document(text: &str, origin: &str) -> Result<toml::Table, ConfigError> {
    text.parse::<toml::Table>()
        .map_err(|e| syntax_error(text, origin, &e))
}

fn syntax_error(text: &str, origin: &str, e: &toml::de::Error) -> ConfigError {
    let (line, column) = line_column(text, e.span().map_or(0, |s| s.start));
    ConfigError::Syntax {
        file: origin.to_owned(),
        line,
        column,
        reason: one_line(e.message()),
    }
}

/// Parses TOML `text` (named `origin` in errors) into the raw type `T`.
pub fn parse_toml<T: DeserializeOwned>(text: &str, origin: &str) -> Result<T, ConfigError> {
    let deserializer =
        toml::Deserializer::parse(text).map_err(|e| syntax_error(text, origin, &e))?;
    serde_path_to_error::deserialize(deserializer).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        let mut reason = one_line(inner.message());
        // A missing field is reported on the table that lacks it; name the field in the key too.
        if let Some(field) = reason
            .strip_prefix("missing field `")
            .and_then(|rest| rest.split('`').next())
        {
            let key = if path == "." {
                field.to_owned()
            } else {
                format!("{path}.{field}")
            };
            reason = format!("missing key `{field}`");
            return ConfigError::Parse {
                file: origin.to_owned(),
                key,
                reason,
            };
        }
        if let Some(field) = reason
            .strip_prefix("unknown field `")
            .and_then(|rest| rest.split('`').next())
        {
            // serde_path_to_error already ends the path with the unknown key.
            let key = path;
            reason = format!("unknown key `{field}` ({reason})");
            return ConfigError::Parse {
                file: origin.to_owned(),
                key,
                reason,
            };
        }
        ConfigError::Parse {
            file: origin.to_owned(),
            key: path,
            reason,
        }
    })
}

/// Reads and parses a TOML file into the raw type `T`.
pub fn load_toml<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let file = path.display().to_string();
    let text = read_text(path)?;
    parse_toml(&text, &file)
}

/// Reads a configuration file as UTF-8 text, refusing one over [`MAX_FILE_BYTES`] before
/// reading it (and reading at most one byte more, should it grow meanwhile).
pub fn read_text(path: &Path) -> Result<String, ConfigError> {
    use std::io::Read as _;
    let file = path.display().to_string();
    let io = |error| ConfigError::Io {
        file: file.clone(),
        error,
    };
    let handle = std::fs::File::open(path).map_err(io)?;
    let meta = handle.metadata().map_err(io)?;
    if meta.is_dir() {
        return Err(io(std::io::Error::other("is a folder, not a file")));
    }
    let too_large = |bytes| ConfigError::TooLarge {
        file: file.clone(),
        bytes,
        limit: MAX_FILE_BYTES,
    };
    if meta.len() > MAX_FILE_BYTES {
        return Err(too_large(meta.len()));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    handle
        .take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(too_large(bytes.len() as u64));
    }
    String::from_utf8(bytes).map_err(|e| {
        let (line, column) = line_column(
            &String::from_utf8_lossy(e.as_bytes()),
            e.utf8_error().valid_up_to(),
        );
        ConfigError::Syntax {
            file: file.clone(),
            line,
            column,
            reason: "the file is not UTF-8 text".to_owned(),
        }
    })
}

fn one_line(message: &str) -> String {
    message.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Checks that every entry of `values` is finite; names `key[i]` otherwise.
pub fn require_finite(file: &str, key: &str, values: &[f64]) -> Result<(), ConfigError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) if values.len() > 1 => Err(ConfigError::invalid(
            file,
            format!("{key}[{i}]"),
            "must be a finite number",
        )),
        Some(_) => Err(ConfigError::invalid(file, key, "must be a finite number")),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Raw {
        a: f64,
        table: Table,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Table {
        b: u32,
    }

    #[test]
    fn unknown_key_is_named_with_its_table() {
        let err = parse_toml::<Raw>("a = 1.0\n[table]\nb = 2\nc = 3\n", "x.toml").unwrap_err();
        assert_eq!(err.key(), Some("table.c"), "{err}");
        assert!(
            err.to_string().starts_with("x.toml: key `table.c`"),
            "{err}"
        );
    }

    #[test]
    fn missing_key_is_named_with_its_table() {
        let err = parse_toml::<Raw>("a = 1.0\n[table]\n", "x.toml").unwrap_err();
        assert_eq!(err.key(), Some("table.b"), "{err}");
    }

    #[test]
    fn wrong_type_names_the_key() {
        let err = parse_toml::<Raw>("a = \"no\"\n[table]\nb = 2\n", "x.toml").unwrap_err();
        assert_eq!(err.key(), Some("a"), "{err}");
    }

    #[test]
    fn broken_toml_names_the_file_line_and_column() {
        let err = parse_toml::<Raw>("a = 1.0\n[table]\nb = = 2\n", "x.toml").unwrap_err();
        assert!(
            matches!(
                err,
                ConfigError::Syntax {
                    line: 3,
                    column: 5,
                    ..
                }
            ),
            "{err:?}"
        );
        assert!(
            err.to_string().starts_with("x.toml:3:5: TOML syntax error"),
            "{err}"
        );
    }

    #[test]
    fn an_error_inside_a_table_of_a_larger_file_names_that_file_and_the_full_key() {
        let err = parse_toml::<Raw>("a = 1.0\n[table]\n", "/tmp/split/estimator.toml")
            .unwrap_err()
            .within_table("pipeline.toml", "estimator");
        assert_eq!(err.key(), Some("estimator.table.b"), "{err}");
        assert!(
            err.to_string()
                .starts_with("pipeline.toml: key `estimator.table.b`"),
            "{err}"
        );
    }

    #[test]
    fn line_and_column_count_characters_from_one() {
        assert_eq!(line_column("ab\ncd", 0), (1, 1));
        assert_eq!(line_column("ab\ncd", 4), (2, 2));
        assert_eq!(line_column("é = x", 3), (1, 3));
        assert_eq!(line_column("ab", 99), (1, 3));
    }

    #[test]
    fn the_os_error_is_said_once() {
        let err = load_toml::<Raw>(Path::new("/nonexistent/x.toml")).unwrap_err();
        let chained = format!("{:#}", anyhow::Error::new(err));
        assert_eq!(chained.matches("No such file").count(), 1, "{chained}");
    }

    #[test]
    fn a_file_over_the_limit_is_refused_unread() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("big.toml");
        std::fs::write(&path, vec![b'#'; MAX_FILE_BYTES as usize + 1]).unwrap();
        let err = load_toml::<Raw>(&path).unwrap_err();
        assert!(matches!(err, ConfigError::TooLarge { .. }), "{err:?}");
        assert!(err.to_string().contains("at most 1048576 bytes"), "{err}");
    }
}
