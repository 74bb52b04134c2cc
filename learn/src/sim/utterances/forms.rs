//! The loose ways people mention a database value (paper §3.1.5: crowd workers
//! paraphrased what they were shown): "$350" as "350 dollars", "(e.g. …)" as
//! "including …", reordered lists, dropped units. A template slot names a chain
//! of forms; a form that does not fit a value makes the template ineligible.

use std::fmt;
use std::str::FromStr;

use crate::shop::Attribute;

/// One rewriting of a value's text; chains apply left to right.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Form {
    /// Prefixes the indefinite article: "an APS-C … sensor", "a 5x optical zoom".
    A,
    /// "black or silver" → "black and silver".
    And,
    /// Reverses a list of alternatives ("silver or black") or moves ISO to the
    /// front ("ISO 100 to 6400").
    Reordered,
    /// "9 scene modes (e.g. a, b, and c)" → "9 scene modes including a, b, and c".
    Including,
    /// As `Including` with "such as".
    SuchAs,
    /// As `Including` with "like".
    Like,
    /// Drops the examples: "9 scene modes (e.g. …)" → "9 scene modes".
    Count,
    /// Drops the attribute's own noun: "5x optical zoom" → "5x", "compact camera" → "compact".
    Bare,
    /// Abbreviates units: "225 g", "24.1 MP", "9 AF points", "5x zoom", "ISO 100-6400".
    Short,
    /// "$350" → "350 dollars".
    Dollars,
    /// The value's only number: "$350" → "350".
    Number,
    /// The camera name without its brand: "Canon EOS R6" → "EOS R6".
    Model,
    /// The singular unit of a number used as an adjective: "24.1 megapixel".
    Adjective,
}

impl Form {
    const NAMES: [(&'static str, Form); 13] = [
        ("a", Form::A),
        ("and", Form::And),
        ("reordered", Form::Reordered),
        ("including", Form::Including),
        ("such_as", Form::SuchAs),
        ("like", Form::Like),
        ("count", Form::Count),
        ("bare", Form::Bare),
        ("short", Form::Short),
        ("dollars", Form::Dollars),
        ("number", Form::Number),
        ("model", Form::Model),
        ("adjective", Form::Adjective),
    ];

    /// The name used in templates (`{price:dollars}`).
    pub fn name(self) -> &'static str {
        Form::NAMES.iter().find(|(_, f)| *f == self).map_or("", |(n, _)| n)
    }

    /// Rewrites `text` (a value of `attribute`, possibly already rewritten), or
    /// `None` when the form does not fit it.
    pub fn apply(self, attribute: Attribute, text: &str) -> Option<String> {
        match self {
            Form::A => {
                // "a no optical zoom", "an up to 30 seconds" are not English.
                let lower = text.to_ascii_lowercase();
                let no_article = ["no ", "not ", "up to ", "without "];
                (!no_article.iter().any(|p| lower.starts_with(p)))
                    .then(|| format!("{} {text}", article(text)))
            }
            Form::And => {
                let at = text.rfind(" or ")?;
                Some(format!("{} and {}", &text[..at], &text[at + 4..]))
            }
            Form::Reordered => reordered(attribute, text),
            Form::Including => with_examples(text, "including"),
            Form::SuchAs => with_examples(text, "such as"),
            Form::Like => with_examples(text, "like"),
            Form::Count => {
                let (count, _) = split_examples(text)?;
                Some(count.to_owned())
            }
            Form::Bare => bare(attribute, text),
            Form::Short => short(attribute, text),
            Form::Dollars => {
                let amount = text.strip_prefix('$')?;
                amount.chars().all(|c| c.is_ascii_digit() || c == '.' || c == ',').then_some(())?;
                Some(format!("{amount} dollars"))
            }
            Form::Number => {
                let outside = split_examples(text).map_or(text, |(count, _)| count);
                let mut numbers = numbers(outside);
                let first = numbers.next()?;
                numbers.next().is_none().then(|| first.to_owned())
            }
            Form::Model => {
                if attribute != Attribute::CameraName {
                    return None;
                }
                let (_, model) = text.split_once(' ')?;
                Some(model.trim().to_owned())
            }
            Form::Adjective => {
                let (number, unit) = text.split_once(' ')?;
                numbers(number).next()?;
                let singular = match unit {
                    "megapixels" => "megapixel",
                    "grams" => "gram",
                    _ => return None,
                };
                Some(format!("{number} {singular}"))
            }
        }
    }
}

impl fmt::Display for Form {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Form {
    type Err = String;

    fn from_str(name: &str) -> Result<Form, String> {
        Form::NAMES.iter().find(|(n, _)| *n == name).map(|(_, f)| *f).ok_or_else(|| {
            let known: Vec<&str> = Form::NAMES.iter().map(|(n, _)| *n).collect();
            format!("unknown form {name:?} (known: {})", known.join(", "))
        })
    }
}

/// "a" or "an" by the sound of the first word (digits read as English numbers).
fn article(text: &str) -> &'static str {
    let first = text.split_whitespace().next().unwrap_or("");
    let lower = first.to_ascii_lowercase();
    if lower.starts_with(|c: char| c.is_ascii_digit()) {
        let digits: String = lower.chars().take_while(|c| c.is_ascii_digit()).collect();
        let an = digits.starts_with('8') || digits == "11" || digits == "18";
        return if an { "an" } else { "a" };
    }
    let consonant_sound = ["uni", "use", "one", "eu"].iter().any(|p| lower.starts_with(p));
    if lower.starts_with(['a', 'e', 'i', 'o', 'u']) && !consonant_sound { "an" } else { "a" }
}

/// Splits "9 scene modes (e.g. a, b, and c)" into ("9 scene modes", "a, b, and c").
fn split_examples(text: &str) -> Option<(&str, &str)> {
    let open = text.find(" (e.g.")?;
    let inner = text[open + 6..].strip_suffix(')')?;
    Some((text[..open].trim_end(), inner.trim()))
}

fn with_examples(text: &str, joiner: &str) -> Option<String> {
    let (count, examples) = split_examples(text)?;
    Some(format!("{count} {joiner} {examples}"))
}

/// The numbers in a text as written ("1/2.3", "24.1", "18", "55").
pub fn numbers(text: &str) -> impl Iterator<Item = &str> {
    text.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '/'))
        .map(|t| t.trim_matches(|c| c == '.' || c == '/'))
        .filter(|t| t.starts_with(|c: char| c.is_ascii_digit()))
}

fn reordered(attribute: Attribute, text: &str) -> Option<String> {
    match attribute {
        Attribute::Iso => {
            let range = text.strip_suffix(" ISO")?;
            Some(format!("ISO {range}"))
        }
        _ => {
            // Alternatives "a, b, or c" / "a or b", reversed.
            let at = text.rfind(" or ")?;
            let (head, last) = (&text[..at], &text[at + 4..]);
            let mut items: Vec<&str> = head.split(", ").map(|s| s.trim_end_matches(',')).collect();
            items.push(last);
            if items.iter().any(|i| i.is_empty() || i.contains(" and ")) {
                return None;
            }
            items.reverse();
            let (last, rest) = items.split_last()?;
            let comma = if rest.len() > 1 { "," } else { "" };
            Some(format!("{}{comma} or {last}", rest.join(", ")))
        }
    }
}

fn bare(attribute: Attribute, text: &str) -> Option<String> {
    let (noun, numeric) = match attribute {
        Attribute::CameraType => (" camera", false),
        Attribute::OpticalZoom => (" optical zoom", true),
        Attribute::AutofocusPoints => (" autofocus points", true),
        Attribute::SensorSize => (" sensor", false),
        Attribute::Settings => (" settings", false),
        Attribute::Resolution => (" megapixels", true),
        Attribute::Iso => {
            let rest = text.strip_suffix(" ISO").or(text.strip_prefix("ISO "))?;
            return rest.contains(|c: char| c.is_ascii_digit()).then(|| rest.to_owned());
        }
        _ => return None,
    };
    let at = text.find(noun)?;
    let rest = &text[at + noun.len()..];
    // Only a whole word: "camera" but not "cameras".
    if rest.starts_with(|c: char| c.is_alphanumeric()) {
        return None;
    }
    let bare = format!("{}{rest}", &text[..at]).trim().to_owned();
    // What is left must still say something: "no optical zoom" has no bare form.
    let says = if numeric {
        bare.starts_with(|c: char| c.is_ascii_digit())
    } else {
        !bare.is_empty() && !bare.to_ascii_lowercase().starts_with("no ") && bare != "no"
    };
    says.then_some(bare)
}

fn short(attribute: Attribute, text: &str) -> Option<String> {
    let (long, abbreviation) = match attribute {
        Attribute::Weight => (" grams", " g"),
        Attribute::Resolution => (" megapixels", " MP"),
        Attribute::AutofocusPoints => (" autofocus points", " AF points"),
        Attribute::OpticalZoom => (" optical zoom", " zoom"),
        Attribute::LongExposure => (" seconds", " sec"),
        Attribute::Iso => {
            let range = text.strip_suffix(" ISO")?;
            let (low, high) = range.split_once(" to ")?;
            let numeric = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_digit());
            return (numeric(low) && numeric(high)).then(|| format!("ISO {low}-{high}"));
        }
        _ => return None,
    };
    text.contains(long).then(|| text.replacen(long, abbreviation, 1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use Attribute::*;

    #[track_caller]
    fn check(form: Form, attribute: Attribute, value: &str, expect: Option<&str>) {
        assert_eq!(form.apply(attribute, value).as_deref(), expect, "{form} of {value:?}");
    }

    #[test]
    fn forms_rewrite_values_loosely() {
        let modes = "9 scene modes (e.g. portrait, food, and sports)";
        check(
            Form::Including,
            PresetModes,
            modes,
            Some("9 scene modes including portrait, food, and sports"),
        );
        check(
            Form::SuchAs,
            Effects,
            modes,
            Some("9 scene modes such as portrait, food, and sports"),
        );
        check(Form::Count, PresetModes, modes, Some("9 scene modes"));
        check(Form::Including, PresetModes, "9 scene modes", None);
        check(Form::Dollars, Price, "$350", Some("350 dollars"));
        check(Form::Number, Price, "$350", Some("350"));
        check(Form::Number, Iso, "100 to 6400 ISO", None);
        check(Form::Number, PresetModes, modes, Some("9"));
        check(Form::And, Color, "black or silver", Some("black and silver"));
        check(Form::And, Color, "black", None);
        check(Form::Reordered, Color, "black or silver", Some("silver or black"));
        check(Form::Reordered, Color, "red, black, or white", Some("white, black, or red"));
        check(Form::Reordered, Iso, "100 to 6400 ISO", Some("ISO 100 to 6400"));
        check(
            Form::Bare,
            OpticalZoom,
            "3x optical zoom with the 18-55 mm kit lens",
            Some("3x with the 18-55 mm kit lens"),
        );
        check(Form::Bare, CameraType, "compact digital camera", Some("compact digital"));
        check(Form::Bare, CameraType, "action cam", None);
        check(Form::Bare, Iso, "800 ISO film", None);
        check(Form::Bare, OpticalZoom, "no optical zoom", None);
        check(Form::A, OpticalZoom, "no optical zoom", None);
        check(Form::A, LongExposure, "up to 30 seconds", None);
        check(Form::Short, Weight, "475 grams", Some("475 g"));
        check(Form::Short, Iso, "100 to 6400 ISO", Some("ISO 100-6400"));
        check(Form::Short, Iso, "up to 6400 ISO", None);
        check(Form::Model, CameraName, "Canon EOS R6", Some("EOS R6"));
        check(Form::Model, CameraName, "Leica", None);
        check(Form::Adjective, Resolution, "24.1 megapixels", Some("24.1 megapixel"));
    }

    #[test]
    fn articles_follow_the_sound() {
        check(
            Form::A,
            SensorSize,
            "APS-C (22.3 x 14.9 mm) CMOS sensor",
            Some("an APS-C (22.3 x 14.9 mm) CMOS sensor"),
        );
        check(Form::A, OpticalZoom, "8x optical zoom", Some("an 8x optical zoom"));
        check(Form::A, OpticalZoom, "5x optical zoom", Some("a 5x optical zoom"));
        check(Form::A, SensorSize, "1 inch CMOS sensor", Some("a 1 inch CMOS sensor"));
        check(Form::A, CameraType, "instant film camera", Some("an instant film camera"));
        check(Form::A, CameraType, "universal camera", Some("a universal camera"));
    }

    #[test]
    fn numbers_are_found_as_written() {
        let found: Vec<&str> = numbers("1/2.3 inch, $4,995 and 18-55 mm.").collect();
        assert_eq!(found, ["1/2.3", "4", "995", "18", "55"]);
        assert_eq!("such_as".parse::<Form>(), Ok(Form::SuchAs));
        assert!("loud".parse::<Form>().unwrap_err().contains("unknown form \"loud\""));
    }
}
