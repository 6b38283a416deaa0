//! Reading a scene file: TOML → [`Scene`], with errors that say where (file:line:column), which
//! field (its path, `cycle.p_max`) and what is allowed. The order is: TOML syntax, the
//! `version` key (before anything else, so that a file of a newer format is refused as such
//! rather than for its new keys), the fields (`deny_unknown_fields`: unknown keys, wrong types
//! and unknown names come from serde with the expected values), then the values' ranges
//! ([`Scene::validate`]), located by the field's path in the file.

use crate::scene::{Scene, VERSION};
use granpack_core::ParamError;
use serde::Deserialize;
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml::de::{DeTable, DeValue, Deserializer};

/// A place in a scene file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The file as the user named it (`<scene>` for a string).
    pub file: String,
    /// Line, from 1.
    pub line: usize,
    /// Column in characters, from 1.
    pub column: usize,
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}:{}", self.file, self.line, self.column)
    }
}

/// Why a scene cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file cannot be read.
    #[error("{}: cannot read the scene file: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The system's error.
        source: std::io::Error,
    },
    /// Not TOML, an unknown key, a value of the wrong type or an unknown name; the message is
    /// toml's and serde's, with the expected keys or values.
    #[error("{at}: {}{message}", field.as_ref().map(|f| format!("{f}: ")).unwrap_or_default())]
    Toml {
        /// Where.
        at: Location,
        /// The field's path, when the error is inside one.
        field: Option<String>,
        /// What is wrong and what is expected.
        message: String,
    },
    /// The file has no `version` key.
    #[error("{file}: no `version` key: add `version = {VERSION}` (allowed: {VERSION})")]
    MissingVersion {
        /// The file.
        file: String,
    },
    /// The file's version is not the one this code reads.
    #[error(
        "{at}: version = {found}: this granpack reads scene files of version {VERSION} only (allowed: {VERSION}){}",
        if *found > i64::from(VERSION) { "; the file was written for a newer granpack" } else { "" }
    )]
    Version {
        /// Where the key is.
        at: Location,
        /// Its value.
        found: i64,
    },
    /// A value out of its allowed range (located in the file when the file sets it).
    #[error("{}{error}", match (at, file) {
        (Some(a), _) => format!("{a}: "),
        (None, Some(f)) => format!("{f}: "),
        _ => String::new(),
    })]
    Invalid {
        /// Where the value is set, when the file sets it.
        at: Option<Location>,
        /// The file.
        file: Option<String>,
        /// The field (its path in the file), the value and the allowed range.
        error: Box<ParamError>,
    },
    /// A value out of its allowed range, not from a file (an override).
    #[error(transparent)]
    Param(#[from] ParamError),
}

impl SceneError {
    /// The path of the field at fault (`cycle.p_max`, `version`), when there is one.
    pub fn field(&self) -> Option<&str> {
        match self {
            SceneError::Toml { field, .. } => field.as_deref(),
            SceneError::MissingVersion { .. } | SceneError::Version { .. } => Some("version"),
            SceneError::Invalid { error, .. } => Some(&error.field),
            SceneError::Param(error) => Some(&error.field),
            SceneError::Read { .. } => None,
        }
    }

    /// The place in the file, when known.
    pub fn location(&self) -> Option<&Location> {
        match self {
            SceneError::Toml { at, .. } | SceneError::Version { at, .. } => Some(at),
            SceneError::Invalid { at, .. } => at.as_ref(),
            _ => None,
        }
    }
}

impl Scene {
    /// Read and validate a scene file; see [`Scene::from_toml`].
    pub fn from_path(path: impl AsRef<Path>) -> Result<Scene, SceneError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| SceneError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Scene::from_bytes(&bytes, &path.display().to_string())
    }

    /// [`Scene::from_toml`] of the bytes of a file: bytes that are not UTF-8 text are refused
    /// at the place of the first invalid byte.
    pub fn from_bytes(bytes: &[u8], name: &str) -> Result<Scene, SceneError> {
        match std::str::from_utf8(bytes) {
            Ok(text) => Scene::from_toml(text, name),
            Err(e) => {
                let good = std::str::from_utf8(&bytes[..e.valid_up_to()]).expect("valid prefix");
                Err(SceneError::Toml {
                    at: location(good, name, good.len()),
                    field: None,
                    message: "not UTF-8 text (a scene file is TOML)".into(),
                })
            }
        }
    }

    /// Parse and validate the TOML text of a scene; `name` is the file named in errors. Keys
    /// not in the file take their defaults (the paper, with the preset's N and samples);
    /// `version = 1` is required. [`std::str::FromStr`] does the same with the name `<scene>`.
    pub fn from_toml(text: &str, name: &str) -> Result<Scene, SceneError> {
        let at = |span: Option<Range<usize>>| location(text, name, span.map_or(0, |s| s.start));
        let doc = DeTable::parse(text).map_err(|e| SceneError::Toml {
            at: at(e.span()),
            field: None,
            message: e.message().trim().to_string(),
        })?;
        let toml_error = |e: toml::de::Error| SceneError::Toml {
            at: at(e.span()),
            field: e.span().and_then(|s| path_at(doc.get_ref(), s.start)),
            message: e.message().trim().to_string(),
        };
        #[derive(Deserialize)]
        struct Head {
            version: Option<i64>,
        }
        let head = Head::deserialize(Deserializer::from(doc.clone())).map_err(toml_error)?;
        let version_at = || at(span_of(doc.get_ref(), "version"));
        match head.version {
            None => {
                return Err(SceneError::MissingVersion {
                    file: name.to_string(),
                });
            }
            Some(v) if v != i64::from(VERSION) => {
                return Err(SceneError::Version {
                    at: version_at(),
                    found: v,
                });
            }
            Some(_) => {}
        }
        let scene = Scene::deserialize(Deserializer::from(doc.clone())).map_err(toml_error)?;
        scene.validate().map_err(|error| SceneError::Invalid {
            at: span_of(doc.get_ref(), &error.field).map(|s| location(text, name, s.start)),
            file: Some(name.to_string()),
            error: Box::new(error),
        })?;
        Ok(scene)
    }
}

impl std::str::FromStr for Scene {
    type Err = SceneError;
    fn from_str(text: &str) -> Result<Scene, SceneError> {
        Scene::from_toml(text, "<scene>")
    }
}

/// Line and column (from 1) of byte `offset` of `text`.
fn location(text: &str, name: &str, offset: usize) -> Location {
    let mut end = offset.min(text.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let before = &text[..end];
    Location {
        file: name.to_string(),
        line: before.matches('\n').count() + 1,
        column: before.rsplit('\n').next().unwrap_or("").chars().count() + 1,
    }
}

/// The path (`cycle.rate_cap.proportional.band`, `protocols[1]`) of the innermost key or value
/// whose span holds byte `pos`.
fn path_at(table: &DeTable, pos: usize) -> Option<String> {
    fn in_value(v: &DeValue, pos: usize, name: &str) -> Option<String> {
        match v {
            DeValue::Table(t) => in_table(t, pos, name),
            DeValue::Array(a) => a.iter().enumerate().find_map(|(i, item)| {
                let name = format!("{name}[{i}]");
                in_value(item.get_ref(), pos, &name)
                    .or_else(|| item.span().contains(&pos).then_some(name))
            }),
            _ => None,
        }
    }
    fn in_table(t: &DeTable, pos: usize, prefix: &str) -> Option<String> {
        t.iter().find_map(|(k, v)| {
            let name = if prefix.is_empty() {
                k.get_ref().to_string()
            } else {
                format!("{prefix}.{}", k.get_ref())
            };
            in_value(v.get_ref(), pos, &name)
                .or_else(|| (k.span().contains(&pos) || v.span().contains(&pos)).then_some(name))
        })
    }
    in_table(table, pos, "")
}

/// The span of the value at `path` (dotted keys), if the file sets it.
fn span_of(table: &DeTable, path: &str) -> Option<Range<usize>> {
    let mut t = table;
    let mut keys = path.split('.').peekable();
    while let Some(key) = keys.next() {
        let (_, v) = t.iter().find(|(k, _)| k.get_ref().as_ref() == key)?;
        if keys.peek().is_none() {
            return Some(v.span());
        }
        match v.get_ref() {
            DeValue::Table(inner) => t = inner,
            _ => return Some(v.span()),
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> SceneError {
        Scene::from_toml(text, "s.toml").unwrap_err()
    }

    #[test]
    fn a_minimal_file_is_the_paper_and_keys_override_the_preset() {
        assert_eq!(
            Scene::from_toml("version = 1\n", "s").unwrap(),
            Scene::default()
        );
        let s: Scene = "version = 1\npreset = \"quick\"\ngrains = 100\n"
            .parse()
            .unwrap();
        assert_eq!((s.grains(), s.samples()), (100, 3));
    }

    #[test]
    fn errors_name_the_line_the_field_and_the_allowed_values() {
        let e = err("version = 1\n\n[cycle]\npmax = 1e5\n");
        let s = e.to_string();
        assert!(
            s.starts_with("s.toml:4:1: cycle.pmax: unknown field `pmax`"),
            "{s}"
        );
        assert!(s.contains("`p_max`"), "{s}");

        let e = err("version = 1\ngrains = \"many\"\n");
        assert_eq!(e.field(), Some("grains"));
        assert_eq!(e.location().unwrap().line, 2);
        assert!(e.to_string().contains("expected"), "{e}");

        let e = err("version = 1\nprotocols = [\"A\", \"E\"]\n");
        assert_eq!(e.field(), Some("protocols[1]"), "{e}");
        assert!(e.to_string().contains("`A`, `B`, `C`, `D`"), "{e}");

        let e = err("version = 1\n[cycle]\np_min = 1e4\np_max = -1.0\n");
        assert_eq!(e.field(), Some("cycle.p_max"));
        assert_eq!(e.location().unwrap().line, 4);
        assert!(e.to_string().contains("allowed range is [10000, "), "{e}");

        let e = err(
            "version = 1\n[cycle]\nrate_cap = { proportional = { band = 0.0, far_inertia = 1e-4 } }\n",
        );
        assert_eq!(e.field(), Some("cycle.rate_cap.proportional.band"), "{e}");
        assert_eq!(e.location().unwrap().line, 3);

        let e = err("version = 1\n[assembly]\nmax_inertia = 2.0\n");
        assert_eq!(e.field(), Some("assembly.max_inertia"), "{e}");

        let e = err("version = 1\n[assembly]\nrecompression_max_inertia = 0.0\n");
        assert_eq!(e.field(), Some("assembly.recompression_max_inertia"), "{e}");
        assert_eq!(e.location().unwrap().line, 3);

        let e = err("version = 1\n[material]\npoisson_ratio = 0.5\n");
        assert_eq!(e.field(), Some("material.poisson_ratio"), "{e}");
        assert!(e.to_string().contains("(-1, 0.5)"), "{e}");

        // The preset's N is valid; a small N from the file is located.
        let e = err("version = 1\ngrains = 10\n");
        assert_eq!((e.field(), e.location().unwrap().line), (Some("grains"), 2));
    }

    #[test]
    fn version_is_required_and_checked_first() {
        let e = err("grains = 100\n");
        assert!(matches!(e, SceneError::MissingVersion { .. }), "{e}");
        assert!(e.to_string().contains("version = 1"), "{e}");
        // A newer file is refused for its version, not for the keys it adds.
        let e = err("grains = 100\nversion = 2\nnew_key = true\n");
        assert!(matches!(e, SceneError::Version { found: 2, .. }), "{e}");
        assert_eq!(e.location().unwrap().line, 2);
        assert!(e.to_string().contains("newer granpack"), "{e}");
        let e = err("version = \"1\"\n");
        assert_eq!(e.field(), Some("version"), "{e}");
    }

    #[test]
    fn syntax_errors_have_a_line() {
        let e = err("version = 1\ngrains = = 3\n");
        assert_eq!(e.location().unwrap().line, 2, "{e}");
    }
}
