//! A study's name and error categories on its page (issue 21, 7). The name can change at any
//! time (exports and the results name the study by it from then on); the categories only until
//! the first label or adjudication, since a label's category must stay one the study offers.

use leptos::prelude::*;

use crate::error::AppError;
use crate::pages::login::{FormError, error_text};

/// The most categories a study may offer: the keys 1 – 9 choose them.
#[cfg_attr(not(feature = "ssr"), allow(dead_code))]
pub const MAX_CATEGORIES: usize = 9;

/// Renames the study; the name must be free.
#[server(endpoint = "rename_study")]
pub async fn rename_study(csrf: String, study: i64, name: String) -> Result<(), AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(Some(crate::auth::Role::Researcher)).await?;
    crate::auth::ssr::check_csrf(&viewer, &csrf)?;
    let name = name.trim();
    if name.is_empty() || name.chars().count() > 200 || name.chars().any(char::is_control) {
        return Err(AppError::BadRequest(
            "a study name needs 1 to 200 characters and no control characters".into(),
        ));
    }
    let taken = crate::sql!(
        &state.pool,
        one,
        r#"SELECT COUNT(*) AS "n!: i64" FROM studies WHERE name = $1 AND id <> $2"#,
        name,
        study
    )?;
    if taken > 0 {
        return Err(AppError::BadRequest(format!("another study is called {name:?}")));
    }
    let changed = crate::sql!(
        &state.pool,
        execute,
        "UPDATE studies SET name = $1 WHERE id = $2",
        name,
        study
    )?;
    if changed == 0 {
        return Err(AppError::NotFound);
    }
    Ok(())
}

/// The categories of a form: one per line, trimmed, blank lines dropped, spaces as `_` (how the
/// paper's are written), each used once, 1 to [`MAX_CATEGORIES`] of them.
#[cfg_attr(not(feature = "ssr"), allow(dead_code))]
pub fn parse_categories(text: &str) -> Result<Vec<String>, String> {
    let mut categories: Vec<String> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        if line.chars().count() > 64 || line.chars().any(char::is_control) || line.contains(',') {
            return Err(format!(
                "line {}: a category has at most 64 characters, no commas or control characters",
                n + 1
            ));
        }
        let code = line.split_whitespace().collect::<Vec<_>>().join("_").to_lowercase();
        if categories.contains(&code) {
            return Err(format!("line {}: {:?} is listed twice", n + 1, line));
        }
        categories.push(code);
    }
    if categories.is_empty() || categories.len() > MAX_CATEGORIES {
        return Err(format!(
            "a study needs 1 to {MAX_CATEGORIES} error categories (the keys 1 – 9 pick them), got {}",
            categories.len()
        ));
    }
    Ok(categories)
}

/// Replaces the study's error categories, refused once anyone has labelled or adjudicated.
#[server(endpoint = "set_categories")]
pub async fn set_categories(csrf: String, study: i64, categories: String) -> Result<(), AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(Some(crate::auth::Role::Researcher)).await?;
    crate::auth::ssr::check_csrf(&viewer, &csrf)?;
    let list = parse_categories(&categories).map_err(AppError::BadRequest)?;
    let json = serde_json::to_string(&list).map_err(|_| AppError::Internal)?;
    // The check and the change in one statement: a label landing meanwhile cannot slip between.
    let changed = crate::sql!(
        &state.writer,
        execute,
        "UPDATE studies SET error_categories = $1 WHERE id = $2
           AND NOT EXISTS (SELECT 1 FROM labels l JOIN outputs o ON o.id = l.output_id
                           JOIN items i ON i.id = o.item_id WHERE i.study_id = $2)
           AND NOT EXISTS (SELECT 1 FROM adjudications a JOIN outputs o ON o.id = a.output_id
                           JOIN items i ON i.id = o.item_id WHERE i.study_id = $2)",
        json,
        study
    )?;
    if changed == 0 {
        let exists = crate::sql!(
            &state.pool,
            one,
            r#"SELECT COUNT(*) AS "count!: i64" FROM studies WHERE id = $1"#,
            study
        )?;
        return Err(if exists == 0 {
            AppError::NotFound
        } else {
            AppError::BadRequest(
                "the error categories are fixed once labeling has started (labels use them)".into(),
            )
        });
    }
    Ok(())
}

/// The name and categories forms of the study page.
#[component]
pub fn StudySettings(
    id: i64,
    name: String,
    categories: Vec<String>,
    labelled: bool,
    csrf: String,
    rename: ServerAction<RenameStudy>,
    recategorise: ServerAction<SetCategories>,
) -> impl IntoView {
    let lines = categories.iter().map(|c| c.replace('_', " ")).collect::<Vec<_>>().join("\n");
    let form_csrf = csrf.clone();
    let categories_form = if labelled {
        view! {
            <p class="muted" id="categories-fixed">
                "The error categories are fixed: labeling has started and labels use them."
            </p>
        }
        .into_any()
    } else {
        view! {
            <ActionForm action=recategorise attr:id="categories-form">
                <input type="hidden" name="csrf" value=form_csrf/>
                <input type="hidden" name="study" value=id/>
                <label>
                    "Error categories, one per line (at most 9; editable until the first label)"
                    <textarea name="categories" rows="8" required>{lines}</textarea>
                </label>
                <button type="submit">"Save categories"</button>
            </ActionForm>
            <FormError message=Signal::derive(move || error_text(&recategorise.value().get()))/>
        }
        .into_any()
    };
    view! {
        <h2>"Settings"</h2>
        <ActionForm action=rename attr:id="rename-form" attr:class="inline">
            <input type="hidden" name="csrf" value=csrf/>
            <input type="hidden" name="study" value=id/>
            <label>"Name " <input type="text" name="name" value=name required maxlength="200"/></label>
            <button type="submit">"Rename"</button>
        </ActionForm>
        <FormError message=Signal::derive(move || error_text(&rename.value().get()))/>
        {categories_form}
    }
}

#[cfg(test)]
mod tests {
    use super::parse_categories;

    #[test]
    fn categories_are_read_one_per_line_or_refused_with_the_line() {
        assert_eq!(
            parse_categories("Wrong attribute\n\n  incorrect   information \n").unwrap(),
            ["wrong_attribute", "incorrect_information"]
        );
        assert_eq!(parse_categories("a\nb\nA").unwrap_err(), "line 3: \"A\" is listed twice");
        assert!(parse_categories("a,b").unwrap_err().starts_with("line 1:"));
        assert!(parse_categories("\n \n").unwrap_err().contains("got 0"));
        let ten = (0..10).map(|i| format!("c{i}")).collect::<Vec<_>>().join("\n");
        assert!(parse_categories(&ten).unwrap_err().contains("got 10"));
    }
}
