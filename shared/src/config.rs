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
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid TOML, or does not match the expected keys and types.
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

    /// The key this error is about.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::Io { .. } => None,
            ConfigError::Parse { key, .. } | ConfigError::Invalid { key, .. } => Some(key),
        }
    }
}

/// Parses TOML `text` (named `origin` in errors) into the raw type `T`.
pub fn parse_toml<T: DeserializeOwned>(text: &str, origin: &str) -> Result<T, ConfigError> {
    let deserializer = toml::Deserializer::parse(text).map_err(|e| ConfigError::Parse {
        file: origin.to_owned(),
        key: ".".to_owned(),
        reason: one_line(e.message()),
    })?;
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
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        file: file.clone(),
        source,
    })?;
    parse_toml(&text, &file)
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
    fn broken_toml_names_the_file() {
        let err = parse_toml::<Raw>("a = = 1", "x.toml").unwrap_err();
        assert!(err.to_string().contains("x.toml"), "{err}");
    }
}
