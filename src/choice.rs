//! Named choices (`--backend gpu`, `--exr-compression zip`, `--plan single-run`) parsed from
//! text with `FromStr`, so that the library needs no command-line parser: the CLI mirrors each
//! choice for clap (`cli::choices`), the Python package and programs that embed the library
//! parse the same words.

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

/// The value among `all` (each with its word) that `given` names, exactly.
pub fn parse<T: Copy>(
    what: &'static str,
    given: &str,
    all: &[(T, &'static str)],
) -> Result<T, UnknownChoice> {
    all.iter()
        .find(|(_, word)| *word == given)
        .map(|&(value, _)| value)
        .ok_or_else(|| UnknownChoice {
            what,
            given: given.to_string(),
            allowed: all.iter().map(|&(_, word)| word).collect(),
        })
}

/// The word of `value` among `all`.
pub fn word<T: Copy + PartialEq>(value: T, all: &[(T, &'static str)]) -> &'static str {
    all.iter()
        .find(|(v, _)| *v == value)
        .map(|&(_, word)| word)
        .expect("every value of a choice has its word")
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [(u8, &str); 2] = [(1, "one"), (2, "two")];

    #[test]
    fn a_word_names_its_value_and_a_bad_word_lists_the_good_ones() {
        assert_eq!(parse("number", "two", &ALL), Ok(2));
        assert_eq!(word(1, &ALL), "one");
        let e = parse("number", "Two", &ALL).unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid value 'Two' for number [possible values: one, two]"
        );
    }
}
