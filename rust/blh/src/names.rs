//! The names by which options are given (basis, form, rank policy, sweep phase,
//! truncation method, model class, parameter, record arrays): one table per enum, parsed in one place, so
//! every front end (bindings, command line, model files) accepts and reports the same words.

use crate::error::{BlhError, Result};

/// An enum whose values are chosen by name.
pub trait Named: Sized + Copy + PartialEq + 'static {
    /// The argument name under which a value is given (named in errors).
    const ARGUMENT: &'static str;
    /// `(name, value)` pairs: each value's canonical name first, then its aliases.
    const NAMES: &'static [(&'static str, Self)];

    /// The value of a name or alias.
    ///
    /// # Errors
    /// [`BlhError::InvalidInput`] naming [`Self::ARGUMENT`] and the canonical names.
    fn from_name(name: &str) -> Result<Self> {
        Self::NAMES
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| *v)
            .ok_or_else(|| BlhError::InvalidInput {
                name: Self::ARGUMENT,
                reason: format!(
                    "unknown {} {name:?}: use {}",
                    Self::ARGUMENT,
                    quoted(Self::canonical_names())
                ),
            })
    }

    /// The canonical name (the first of the value's names).
    fn name(self) -> &'static str {
        Self::NAMES
            .iter()
            .find(|(_, v)| *v == self)
            .map(|(n, _)| *n)
            .expect("every value has a name")
    }

    /// The canonical names, in table order.
    fn canonical_names() -> Vec<&'static str> {
        let mut out: Vec<&'static str> = Vec::new();
        for (i, (n, v)) in Self::NAMES.iter().enumerate() {
            if !Self::NAMES[..i].iter().any(|(_, w)| w == v) {
                out.push(n);
            }
        }
        out
    }
}

/// `"a", "b" or "c"`.
fn quoted(names: Vec<&str>) -> String {
    let q: Vec<String> = names.iter().map(|n| format!("{n:?}")).collect();
    match q.split_last() {
        None => String::new(),
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model_class::ModelClass;
    use crate::{Basis, Form, Parameter, RankPolicy, SweepPhase, TruncationMethod};

    fn round_trip<T: Named + std::fmt::Debug>() {
        let names = T::canonical_names();
        assert!(!names.is_empty());
        for (n, v) in T::NAMES {
            assert_eq!(T::from_name(n).unwrap(), *v, "{n}");
            assert_eq!(T::from_name(v.name()).unwrap(), *v);
            assert!(names.contains(&v.name()));
        }
        let err = T::from_name("no such name").unwrap_err().to_string();
        assert!(err.contains(T::ARGUMENT), "{err}");
        for n in names {
            assert!(err.contains(&format!("{n:?}")), "{err} lacks {n}");
        }
    }

    #[test]
    fn every_table_round_trips_and_refuses_with_the_allowed_names() {
        round_trip::<Basis>();
        round_trip::<Form>();
        round_trip::<RankPolicy>();
        round_trip::<SweepPhase>();
        round_trip::<TruncationMethod>();
        round_trip::<ModelClass>();
        round_trip::<Parameter>();
        assert_eq!(
            Parameter::from_name("x_y").unwrap(),
            Parameter::YieldDisplacement
        );
        assert_eq!(Form::from_name("fitted").unwrap(), Form::Fitted);
        assert_eq!(quoted(vec!["a", "b", "c"]), "\"a\", \"b\" or \"c\"");
    }
}
