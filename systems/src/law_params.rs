//! The parameter table of a material law (a constitutive model or an EOS selected by a
//! scene's [`LawSpec`](mpmice_engine::scene::LawSpec)): the error a law reports about it,
//! naming the parameter, and typed parsing that finds the offending key.

use serde::de::DeserializeOwned;

/// What is wrong with a law's parameters. `parameter` is the key inside the law's table
/// (`None`: the table as a whole); the registry turns it into the full field path, e.g.
/// `materials[0].model.poisson_ratio`.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamError {
    /// The offending key of the law's table, if one is to blame.
    pub parameter: Option<String>,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl ParamError {
    /// A problem with the parameter `parameter`.
    pub fn new(parameter: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            parameter: Some(parameter.into()),
            message: message.into(),
        }
    }

    /// A problem with the table as a whole.
    pub fn whole(message: impl Into<String>) -> Self {
        Self {
            parameter: None,
            message: message.into(),
        }
    }
}

impl From<String> for ParamError {
    fn from(message: String) -> Self {
        Self::whole(message)
    }
}

impl From<&str> for ParamError {
    fn from(message: &str) -> Self {
        Self::whole(message)
    }
}

/// Deserialize a law's parameter table into `T` (unknown keys are rejected if `T` says
/// `deny_unknown_fields`). A key of the wrong type is named; a missing or unknown key is
/// named in the message.
pub fn parse_params<T: DeserializeOwned>(params: &toml::Table) -> Result<T, ParamError> {
    let text = toml::to_string(params).map_err(|e| ParamError::whole(e.to_string()))?;
    toml::from_str::<T>(&text).map_err(|e| {
        // A span inside one line points at one `key = value`; a missing key has the whole
        // table as its span (one line too if the table has one key), and no key to blame.
        let missing = e.message().starts_with("missing field");
        let key = e
            .span()
            .filter(|_| !missing)
            .and_then(|s| text.get(s.clone()).filter(|t| !t.contains('\n')).map(|_| s))
            .and_then(|s| {
                let start = text[..s.start].rfind('\n').map_or(0, |i| i + 1);
                text[start..]
                    .split('=')
                    .next()
                    .map(|k| k.trim().to_string())
            })
            .filter(|k| params.contains_key(k));
        ParamError {
            parameter: key,
            message: e.message().to_string(),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Elastic {
        #[allow(dead_code)]
        youngs_modulus: f64,
        #[allow(dead_code)]
        poisson_ratio: f64,
    }

    fn table(text: &str) -> toml::Table {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn parse_errors_name_the_key_or_the_missing_field() {
        let e = parse_params::<Elastic>(&table("youngs_modulus = 1.0\npoisson_ratio = \"x\""))
            .unwrap_err();
        assert_eq!(e.parameter.as_deref(), Some("poisson_ratio"), "{e:?}");
        let e = parse_params::<Elastic>(&table("youngs_modulus = 1.0")).unwrap_err();
        assert_eq!(e.parameter, None, "{e:?}");
        assert!(e.message.contains("poisson_ratio"), "{e:?}");
        let e = parse_params::<Elastic>(&table(
            "youngs_modulus = 1.0\npoisson_ratio = 0.3\nspeed = 2.0",
        ))
        .unwrap_err();
        assert!(e.message.contains("unknown field `speed`"), "{e:?}");
        assert!(
            parse_params::<Elastic>(&table("youngs_modulus = 1.0\npoisson_ratio = 0.3")).is_ok()
        );
    }
}
