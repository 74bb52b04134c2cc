//! Shopkeeper utterance templates: literal text with slots that copy database
//! values, `{price}`, `{price:dollars}` or `{camera_type:bare:a}` (a chain of
//! [`Form`]s), and the authors' anonymous `{}` (the row's topic). Rendering a
//! template against a database records where each value landed in the text.

use serde::{Deserialize, Serialize};

use super::forms::Form;
use crate::shop::{Attribute, Cell, Database};

/// A slot: the attribute whose value it copies and the forms applied to it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Slot {
    pub attribute: Attribute,
    pub forms: Vec<Form>,
}

/// A piece of a template.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Part {
    Text(String),
    Slot(Slot),
}

/// One shopkeeper utterance template of one (crowd) worker.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Template {
    /// The worker whose style this is (`W07`, or `doering2021` for the authors' resources).
    pub worker: String,
    pub parts: Vec<Part>,
}

/// Where a database value was copied into an utterance: the cell and the byte
/// range `start..end` of the utterance that renders it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Mention {
    pub cell: Cell,
    pub start: usize,
    pub end: usize,
}

/// A filled template.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rendered {
    pub text: String,
    pub mentions: Vec<Mention>,
}

impl Template {
    /// Parses template text; `{}` stands for `topic`'s value.
    pub fn parse(worker: &str, text: &str, topic: Option<Attribute>) -> Result<Template, String> {
        let mut parts = Vec::new();
        let mut literal = String::new();
        let mut rest = text;
        while let Some(open) = rest.find(['{', '}']) {
            if rest[open..].starts_with('}') {
                return Err(format!("unmatched '}}' at byte {}", text.len() - rest.len() + open));
            }
            literal.push_str(&rest[..open]);
            let after = &rest[open + 1..];
            let close = after.find('}').ok_or_else(|| "unclosed '{' in template".to_owned())?;
            let spec = &after[..close];
            if spec.contains('{') {
                return Err("nested '{' in template".to_owned());
            }
            if !literal.is_empty() {
                parts.push(Part::Text(std::mem::take(&mut literal)));
            }
            parts.push(Part::Slot(parse_slot(spec, topic)?));
            rest = &after[close + 1..];
        }
        literal.push_str(rest);
        if !literal.is_empty() {
            parts.push(Part::Text(literal));
        }
        Ok(Template { worker: worker.to_owned(), parts })
    }

    /// The attributes of the template's slots, in order, repeats included.
    pub fn attributes(&self) -> impl Iterator<Item = Attribute> + '_ {
        self.parts.iter().filter_map(|p| match p {
            Part::Slot(slot) => Some(slot.attribute),
            Part::Text(_) => None,
        })
    }

    /// Whether the template copies any database value.
    pub fn has_slots(&self) -> bool {
        self.attributes().next().is_some()
    }

    /// Fills the slots from camera row `camera`; `None` when a cell is empty or
    /// a form does not fit its value.
    pub fn render(&self, db: &Database, camera: usize) -> Option<Rendered> {
        let mut text = String::new();
        let mut mentions = Vec::new();
        for part in &self.parts {
            match part {
                Part::Text(literal) => text.push_str(literal),
                Part::Slot(slot) => {
                    let cell = Cell { camera, attribute: slot.attribute };
                    let mut value = db.value(cell)?.to_owned();
                    for form in &slot.forms {
                        value = form.apply(slot.attribute, &value)?;
                    }
                    // A sentence-initial slot is capitalised as a writer would.
                    if text.trim().is_empty() || text.trim_end().ends_with(['.', '!', '?']) {
                        value = capitalise(&value);
                    }
                    let start = text.len();
                    text.push_str(&value);
                    mentions.push(Mention { cell, start, end: text.len() });
                }
            }
        }
        Some(Rendered { text, mentions })
    }
}

fn parse_slot(spec: &str, topic: Option<Attribute>) -> Result<Slot, String> {
    let spec = spec.trim();
    if spec.is_empty() {
        let attribute = topic.ok_or("an anonymous slot {} needs the row's TOPIC")?;
        return Ok(Slot { attribute, forms: Vec::new() });
    }
    let mut pieces = spec.split(':');
    let name = pieces.next().unwrap_or("").trim();
    let attribute = Attribute::from_column(name)
        .ok_or_else(|| format!("unknown attribute {name:?} in slot {{{spec}}}"))?;
    let forms = pieces.map(|f| f.trim().parse::<Form>()).collect::<Result<Vec<_>, _>>()?;
    Ok(Slot { attribute, forms })
}

fn capitalise(text: &str) -> String {
    let mut chars = text.chars();
    match chars.next() {
        Some(first) if first.is_lowercase() => first.to_uppercase().chain(chars).collect(),
        _ => text.to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    fn db() -> Database {
        let header = Attribute::ALL.map(|a| a.column()).join(",");
        let row = |id: &str, name: &str, price: &str| {
            format!(
                "{id},{name},compact camera,black or silver,200 grams,,,{price},20 megapixels,5x optical zoom,manual settings,9 autofocus points,1 inch sensor,100 to 3200 ISO,up to 30 seconds"
            )
        };
        let text = format!(
            "{header}\n{}\n{}\n{}\n",
            row("CAMERA_1", "Canon PowerShot X", "$350"),
            row("CAMERA_2", "Nikon Y", ""),
            row("CAMERA_3", "Sony Z", "$99")
        );
        Database::from_csv_str(&text, Path::new("t.csv")).unwrap()
    }

    #[test]
    fn renders_forms_and_records_mentions() {
        let t =
            Template::parse("W01", "The {camera_name:model} is {price:dollars}!", None).unwrap();
        let r = t.render(&db(), 0).unwrap();
        assert_eq!(r.text, "The PowerShot X is 350 dollars!");
        let spans: Vec<&str> = r.mentions.iter().map(|m| &r.text[m.start..m.end]).collect();
        assert_eq!(spans, ["PowerShot X", "350 dollars"]);
        assert_eq!(r.mentions[1].cell, Cell { camera: 0, attribute: Attribute::Price });
    }

    #[test]
    fn empty_cells_and_unfitting_forms_make_a_template_ineligible() {
        let t = Template::parse("W01", "It costs {price}.", None).unwrap();
        assert!(t.render(&db(), 1).is_none());
        let t = Template::parse("W01", "It has {preset_modes:including}.", None).unwrap();
        assert!(t.render(&db(), 0).is_none());
    }

    #[test]
    fn anonymous_slots_take_the_topic_and_start_sentences_capitalised() {
        let t = Template::parse("doering2021", "{}, that's the color.", Some(Attribute::Color))
            .unwrap();
        assert_eq!(t.render(&db(), 2).unwrap().text, "Black or silver, that's the color.");
        assert!(Template::parse("x", "It is {}.", None).unwrap_err().contains("TOPIC"));
    }

    #[test]
    fn malformed_templates_are_explained() {
        let err = Template::parse("x", "It has {shutter}.", None).unwrap_err();
        assert!(err.contains("unknown attribute \"shutter\""), "{err}");
        let err = Template::parse("x", "It has {price:loud}.", None).unwrap_err();
        assert!(err.contains("unknown form \"loud\""), "{err}");
        assert!(Template::parse("x", "It has {price.", None).unwrap_err().contains("unclosed"));
        assert!(Template::parse("x", "It has price}.", None).unwrap_err().contains("unmatched"));
    }
}
