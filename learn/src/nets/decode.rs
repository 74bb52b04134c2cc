//! Output shopkeeper action decoding (§4.3.3): the arg-max of every head, and the copy step
//! that turns the arg-max speech cluster's typical utterance into what the robot says by writing
//! the value of the arg-max camera's cell over every attribute symbol, from the database given
//! at prediction time. The network never stores a database value, which is what lets the
//! utterance follow the database when products change.

use candle_core::{D, Result, Tensor};

use super::Outputs;
use crate::shop::{ATTRIBUTES, Attribute, CAMERAS, Cell, Database};

/// The decoded action of one row.
#[derive(Clone, Debug, PartialEq)]
pub struct Decoded {
    pub speech: usize,
    pub location: usize,
    pub formation: usize,
    pub target: usize,
    /// Proposed only: the sigmoid camera and attribute indices and the has-information scalar.
    pub indices: Option<Indices>,
}

/// The proposed network's database addressing for one row.
#[derive(Clone, Debug, PartialEq)]
pub struct Indices {
    pub cameras: [f32; CAMERAS],
    pub attributes: [f32; ATTRIBUTES],
    pub has_information: f32,
}

impl Indices {
    /// The arg-max camera row, the one copied from (the authors take it even below 0.5).
    pub fn camera(&self) -> usize {
        argmax(&self.cameras)
    }

    /// The attributes whose index exceeds 0.5 (the sigmoids select several).
    pub fn selected_attributes(&self) -> Vec<Attribute> {
        Attribute::ALL.into_iter().filter(|a| self.attributes[a.index()] > 0.5).collect()
    }
}

fn argmax(values: &[f32]) -> usize {
    let mut best = 0;
    for (i, &v) in values.iter().enumerate() {
        if v > values[best] {
            best = i;
        }
    }
    best
}

fn argmax_rows(xs: &Tensor) -> Result<Vec<usize>> {
    Ok(xs.argmax(D::Minus1)?.to_vec1::<u32>()?.into_iter().map(|i| i as usize).collect())
}

/// Decodes every row of `outputs` (padding rows included; callers skip them).
pub fn decode(outputs: &Outputs) -> Result<Vec<Decoded>> {
    let speech = argmax_rows(&outputs.speech)?;
    let location = argmax_rows(&outputs.location)?;
    let formation = argmax_rows(&outputs.formation)?;
    let target = argmax_rows(&outputs.target)?;
    let indices: Option<Vec<Indices>> = match &outputs.addressing {
        None => None,
        Some(a) => {
            let cameras = candle_nn::ops::sigmoid(&a.camera_logits)?.to_vec2::<f32>()?;
            let attributes = candle_nn::ops::sigmoid(&a.attribute_logits)?.to_vec2::<f32>()?;
            let has = a.has_information.flatten_all()?.to_vec1::<f32>()?;
            Some(
                cameras
                    .iter()
                    .zip(&attributes)
                    .zip(has)
                    .map(|((c, a), h)| Indices {
                        cameras: std::array::from_fn(|i| c[i]),
                        attributes: std::array::from_fn(|i| a[i]),
                        has_information: h,
                    })
                    .collect(),
            )
        }
    };
    Ok((0..speech.len())
        .map(|r| Decoded {
            speech: speech[r],
            location: location[r],
            formation: formation[r],
            target: target[r],
            indices: indices.as_ref().map(|i| i[r].clone()),
        })
        .collect())
}

/// An utterance after the copy step.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Filled {
    pub text: String,
    /// The cells copied, in order of their symbols; `copied_empty` those without information,
    /// which became empty text (as in the authors' decoder).
    pub copied: Vec<Cell>,
    pub copied_empty: Vec<Cell>,
}

/// Replaces every attribute symbol (`<price>`, case ignored) in `template` by the value of that
/// attribute of camera row `camera` in `database`. Unknown `<…>` text is left alone; runs of
/// spaces left by empty cells are collapsed.
pub fn fill_symbols(template: &str, camera: usize, database: &Database) -> Filled {
    let mut text = String::with_capacity(template.len());
    let (mut copied, mut copied_empty) = (Vec::new(), Vec::new());
    let mut rest = template;
    while let Some(open) = rest.find('<') {
        text.push_str(&rest[..open]);
        let after = &rest[open..];
        match symbol_at(after) {
            Some((attribute, close)) => {
                let cell = Cell { camera, attribute };
                match database.value(cell) {
                    Some(value) => text.push_str(value),
                    None => copied_empty.push(cell),
                }
                copied.push(cell);
                rest = &after[close + 1..];
            }
            None => {
                text.push('<');
                rest = &after[1..];
            }
        }
    }
    text.push_str(rest);
    let text = if copied_empty.is_empty() {
        text
    } else {
        text.split_whitespace().collect::<Vec<_>>().join(" ")
    };
    Filled { text, copied, copied_empty }
}

/// The attribute symbol `after` starts with (`<price>`, case ignored) and the index of its
/// `>`; `None` when the `<…>` names no attribute.
fn symbol_at(after: &str) -> Option<(Attribute, usize)> {
    let close = after.find('>')?;
    let name = &after[1..close];
    Attribute::ALL.into_iter().find(|a| a.column().eq_ignore_ascii_case(name)).map(|a| (a, close))
}

/// The attributes of a template's symbols, in order: what [`fill_symbols`] copies, whatever
/// the camera.
pub fn symbols(template: &str) -> Vec<Attribute> {
    let mut out = Vec::new();
    let mut rest = template;
    while let Some(open) = rest.find('<') {
        let after = &rest[open..];
        match symbol_at(after) {
            Some((attribute, close)) => {
                out.push(attribute);
                rest = &after[close + 1..];
            }
            None => rest = &after[1..],
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    fn database() -> Database {
        let header = Attribute::ALL.map(|a| a.column()).join(",");
        let row = |id: &str, name: &str, price: &str| {
            format!("{id},{name},compact,black,200 g,,,{price},,,,,,,")
        };
        let text = format!(
            "{header}\n{}\n{}\n{}\n",
            row("CAMERA_1", "Alpha", "$350"),
            row("CAMERA_2", "Beta", ""),
            row("CAMERA_3", "Gamma", "$99")
        );
        Database::from_csv_str(&text, Path::new("d.csv")).unwrap()
    }

    #[track_caller]
    fn check(template: &str, camera: usize, expect: &str, empty: usize) {
        let filled = fill_symbols(template, camera, &database());
        assert_eq!(filled.text, expect);
        assert_eq!(filled.copied_empty.len(), empty);
    }

    #[test]
    fn symbols_are_read_from_a_template() {
        assert_eq!(
            symbols("it costs <price> and weighs <weight>."),
            [Attribute::Price, Attribute::Weight]
        );
        assert_eq!(symbols("the iso goes 100 to 6400."), []);
        assert_eq!(symbols("a <nonsense> and <ISO>"), [Attribute::Iso]);
        let template = "the <CAMERA_NAME> costs <Price> .";
        let copied: Vec<Attribute> =
            fill_symbols(template, 0, &database()).copied.iter().map(|c| c.attribute).collect();
        assert_eq!(symbols(template), copied);
    }

    #[test]
    fn copies_the_cells_of_the_chosen_camera() {
        check("the <camera_name> costs <price> .", 0, "the Alpha costs $350 .", 0);
        check("the <CAMERA_NAME> costs <Price> .", 2, "the Gamma costs $99 .", 0);
        check("it costs <price> .", 1, "it costs .", 1);
        check("a <b> and < c", 0, "a <b> and < c", 0);
        check("no symbols here", 1, "no symbols here", 0);
        check("<color><weight>", 0, "black200 g", 0);
        check("", 0, "", 0);
    }

    #[test]
    fn argmax_takes_the_first_maximum() {
        assert_eq!(argmax(&[0.1, 0.7, 0.7]), 1);
        let indices = Indices {
            cameras: [0.2, 0.1, 0.3],
            attributes: std::array::from_fn(|i| if i == 7 { 0.9 } else { 0.1 }),
            has_information: 0.5,
        };
        assert_eq!(indices.camera(), 2);
        assert_eq!(indices.selected_attributes(), [Attribute::Price]);
    }
}
