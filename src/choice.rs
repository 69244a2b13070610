//! Named choices (`--backend gpu`, `--exr-compression zip`, `--plan single-run`) parsed from
//! text with `FromStr`, so that the library needs no command-line parser: each choice lists its
//! values with their words and a line of help ([`Choice`]), from which the CLI builds clap's
//! parser (`cli::choices`); the Python package and programs that embed the library parse the
//! same words.

/// A named choice: every value with its word and a line of help for a front end's listing.
pub trait Choice: Copy + PartialEq + Send + Sync + 'static {
    /// Every value, its word and what it does, in order.
    fn all() -> &'static [(Self, &'static str, &'static str)];
}

/// Implements [`Choice`] (from the type's `ALL` table of value, word and help), `FromStr`
/// (the error naming the choice as `$what`), `Display` and `name()` (the word) for a choice.
macro_rules! named_choice {
    ($t:ty, $what:expr) => {
        impl $crate::choice::Choice for $t {
            fn all() -> &'static [(Self, &'static str, &'static str)] {
                &Self::ALL
            }
        }

        impl std::str::FromStr for $t {
            type Err = $crate::choice::UnknownChoice;
            fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
                $crate::choice::parse($what, s)
            }
        }

        impl $t {
            /// The word that names this value, as the command line and the manifests spell it.
            pub fn name(self) -> &'static str {
                $crate::choice::word(self)
            }
        }

        impl std::fmt::Display for $t {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}
pub(crate) use named_choice;

/// A word that names none of a choice's values.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid value '{given}' for {what} [possible values: {}]", .allowed.join(", "))]
pub struct UnknownChoice {
    /// What the value chooses (`backend`, `EXR compression`, `plan`).
    pub what: &'static str,
    /// The word given.
    pub given: String,
    /// The words that name a value, in order.
    pub allowed: Vec<&'static str>,
}

/// The value of the choice `T` that `given` names, exactly (`what` names the choice in the
/// error).
pub fn parse<T: Choice>(what: &'static str, given: &str) -> Result<T, UnknownChoice> {
    T::all()
        .iter()
        .find(|(_, word, _)| *word == given)
        .map(|&(value, _, _)| value)
        .ok_or_else(|| UnknownChoice {
            what,
            given: given.to_string(),
            allowed: T::all().iter().map(|&(_, word, _)| word).collect(),
        })
}

/// The word of `value`.
pub fn word<T: Choice>(value: T) -> &'static str {
    T::all()
        .iter()
        .find(|(v, _, _)| *v == value)
        .map(|&(_, word, _)| word)
        .expect("every value of a choice has its word")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, Copy, PartialEq)]
    struct Number(u8);

    impl Choice for Number {
        fn all() -> &'static [(Self, &'static str, &'static str)] {
            &[
                (Number(1), "one", "the first"),
                (Number(2), "two", "the second"),
            ]
        }
    }

    #[test]
    fn a_word_names_its_value_and_a_bad_word_lists_the_good_ones() {
        assert_eq!(parse("number", "two"), Ok(Number(2)));
        assert_eq!(word(Number(1)), "one");
        let e = parse::<Number>("number", "Two").unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid value 'Two' for number [possible values: one, two]"
        );
    }
}
