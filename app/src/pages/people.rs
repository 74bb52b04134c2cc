//! Accounts (researchers only): who can sign in, with which role, and creating new evaluator or
//! researcher accounts. Passwords are set here and handed to the person out of band.

use leptos::prelude::*;
use leptos_meta::Title;
use serde::{Deserialize, Serialize};

use super::login::{FormError, error_text};
use crate::auth::{Role, Viewer, current_viewer};
use crate::error::{AppError, ErrorTemplate};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Person {
    pub id: i64,
    pub name: String,
    pub role: String,
    pub studies: i64,
    pub labels: i64,
    pub created_at: String,
}

#[server(endpoint = "people")]
pub async fn list_people() -> Result<Vec<Person>, AppError> {
    let state = expect_context::<crate::state::AppState>();
    crate::auth::ssr::require(Some(Role::Researcher)).await?;
    Ok(sqlx::query_as!(
        Person,
        r#"SELECT u.id AS "id!: i64", u.name, u.role, u.created_at,
                  (SELECT COUNT(*) FROM assignments a WHERE a.user_id = u.id) AS "studies!: i64",
                  (SELECT COUNT(*) FROM labels l WHERE l.evaluator_id = u.id) AS "labels!: i64"
           FROM users u ORDER BY u.role DESC, u.name"#
    )
    .fetch_all(&state.pool)
    .await?)
}

#[server(endpoint = "create_account")]
pub async fn create_account(
    csrf: String,
    name: String,
    password: String,
    role: String,
) -> Result<(), AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(Some(Role::Researcher)).await?;
    crate::auth::ssr::check_csrf(&viewer, &csrf)?;
    let role = Role::from_code(&role)
        .ok_or_else(|| AppError::BadRequest(format!("unknown role {role:?}")))?;
    let mut conn = state.pool.acquire().await?;
    crate::auth::ssr::insert_user(&mut conn, &name, role, &password).await?;
    Ok(())
}

#[component]
pub fn PeoplePage() -> impl IntoView {
    let viewer = Resource::new(|| (), |_| current_viewer());
    view! {
        <Title text="People · Shopkeeper workbench"/>
        <Suspense fallback=|| view! { <p class="muted">"Loading…"</p> }>
            {move || {
                viewer.get().map(|v| match v {
                    Ok(Some(v)) if v.role == Role::Researcher => view! { <People viewer=v/> }.into_any(),
                    Ok(Some(_)) => view! { <ErrorTemplate error=AppError::Forbidden/> }.into_any(),
                    Ok(None) => view! { <ErrorTemplate error=AppError::Unauthorized/> }.into_any(),
                    Err(error) => view! { <ErrorTemplate error/> }.into_any(),
                })
            }}
        </Suspense>
    }
}

#[component]
fn People(viewer: Viewer) -> impl IntoView {
    let create = ServerAction::<CreateAccount>::new();
    let people = Resource::new(move || create.version().get(), |_| list_people());
    view! {
        <section class="panel">
            <h1>"People"</h1>
            <Suspense fallback=|| ()>
                {move || {
                    people.get().map(|list| match list {
                        Ok(list) => view! {
                            <table id="people">
                                <thead>
                                    <tr>
                                        <th scope="col">"Name"</th>
                                        <th scope="col">"Role"</th>
                                        <th scope="col" class="num">"Studies"</th>
                                        <th scope="col" class="num">"Labels"</th>
                                        <th scope="col">"Since"</th>
                                    </tr>
                                </thead>
                                <tbody>
                                    {list.into_iter().map(|p| view! {
                                        <tr>
                                            <td>{p.name}</td>
                                            <td>{p.role}</td>
                                            <td class="num">{p.studies}</td>
                                            <td class="num">{p.labels}</td>
                                            <td><time datetime=p.created_at.clone()>{crate::when::readable(&p.created_at)}</time></td>
                                        </tr>
                                    }).collect_view()}
                                </tbody>
                            </table>
                        }.into_any(),
                        Err(error) => view! { <ErrorTemplate error/> }.into_any(),
                    })
                }}
            </Suspense>
            <h2>"New account"</h2>
            <ActionForm action=create attr:id="new-account">
                <input type="hidden" name="csrf" value=viewer.csrf/>
                <label>"Name" <input type="text" name="name" required maxlength="64"/></label>
                <label>
                    "Password (at least 8 characters)"
                    <input type="password" name="password" required minlength="8" autocomplete="new-password"/>
                </label>
                <label>
                    "Role"
                    <select name="role">
                        <option value="evaluator" selected>"evaluator"</option>
                        <option value="researcher">"researcher"</option>
                    </select>
                </label>
                <button type="submit">"Create account"</button>
            </ActionForm>
            <FormError message=Signal::derive(move || error_text(&create.value().get()))/>
        </section>
    }
}
