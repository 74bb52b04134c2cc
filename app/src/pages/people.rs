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
    pub active: bool,
}

#[server(endpoint = "people")]
pub async fn list_people() -> Result<Vec<Person>, AppError> {
    let state = expect_context::<crate::state::AppState>();
    crate::auth::ssr::require(Some(Role::Researcher)).await?;
    Ok(crate::sql!(
        &state.pool,
        all as Person,
        r#"SELECT u.id AS "id!: i64", u.name, u.role, u.created_at,
                  u.deactivated_at IS NULL AS "active!: bool",
                  (SELECT COUNT(*) FROM assignments a WHERE a.user_id = u.id) AS "studies!: i64",
                  (SELECT COUNT(*) FROM labels l WHERE l.evaluator_id = u.id) AS "labels!: i64"
           FROM users u ORDER BY u.role DESC, u.name"#
    )?)
}

/// Creates an account; answers the sentence the form shows ("Created evaluator eva …").
#[server(endpoint = "create_account")]
pub async fn create_account(
    csrf: String,
    name: String,
    password: String,
    role: String,
) -> Result<String, AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(Some(Role::Researcher)).await?;
    crate::auth::ssr::check_csrf(&viewer, &csrf)?;
    let role = Role::from_code(&role)
        .ok_or_else(|| AppError::BadRequest(format!("unknown role {role:?}")))?;
    let mut tx = state.pool.begin().await?;
    crate::auth::ssr::insert_user(&mut tx, &name, role, &password).await?;
    tx.commit().await?;
    Ok(format!(
        "Created {} {}. Hand the password over in person; they can sign in now.",
        role.code(),
        name.trim()
    ))
}

/// Deactivates an account — its sessions end at once, it cannot sign in, its labels and
/// assignments stay — or reactivates it. A researcher cannot deactivate their own account.
#[server(endpoint = "set_account_active")]
pub async fn set_account_active(csrf: String, user: i64, active: bool) -> Result<(), AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(Some(Role::Researcher)).await?;
    crate::auth::ssr::check_csrf(&viewer, &csrf)?;
    if user == viewer.id && !active {
        return Err(AppError::BadRequest("you cannot deactivate your own account".into()));
    }
    crate::auth::ssr::set_active(&state.pool, user, active).await
}

/// Sets a new password for an account (told to the person out of band) and ends its other
/// sessions; a researcher resetting their own keeps the session they are using.
#[server(endpoint = "reset_password")]
pub async fn reset_password(csrf: String, user: i64, password: String) -> Result<String, AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(Some(Role::Researcher)).await?;
    crate::auth::ssr::check_csrf(&viewer, &csrf)?;
    let keep = (user == viewer.id).then_some(viewer.csrf.as_str());
    let name = crate::auth::ssr::set_password(&state.pool, user, &password, keep).await?;
    Ok(format!("New password set for {name}; their other sign-ins have ended."))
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
    let activate = ServerAction::<SetAccountActive>::new();
    let reset = ServerAction::<ResetPassword>::new();
    let people = Resource::new(
        move || create.version().get() + activate.version().get() + reset.version().get(),
        |_| list_people(),
    );
    // After a create goes through, the form is emptied (the confirmation names who was made).
    let form = NodeRef::<leptos::html::Form>::new();
    Effect::new(move |_| {
        if let Some(Ok(_)) = create.value().get()
            && let Some(form) = form.get()
        {
            form.reset();
        }
    });
    let me = viewer.id;
    let csrf = viewer.csrf.clone();
    view! {
        <section class="panel">
            <h1>"People"</h1>
            <Suspense fallback=|| ()>
                {move || {
                    let csrf = csrf.clone();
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
                                        <th scope="col">"Account"</th>
                                    </tr>
                                </thead>
                                <tbody>
                                    {list.into_iter().map(|p| {
                                        let csrf = csrf.clone();
                                        let person = p.name.clone();
                                        view! {
                                            <tr data-person=person class:inactive=!p.active>
                                                <td>{p.name.clone()}</td>
                                                <td>{p.role}</td>
                                                <td class="num">{p.studies}</td>
                                                <td class="num">{p.labels}</td>
                                                <td><time datetime=p.created_at.clone()>{crate::when::readable(&p.created_at)}</time></td>
                                                <td>
                                                    <AccountControls
                                                        id=p.id
                                                        name=p.name
                                                        active=p.active
                                                        me=p.id == me
                                                        csrf
                                                        activate
                                                        reset
                                                    />
                                                </td>
                                            </tr>
                                        }
                                    }).collect_view()}
                                </tbody>
                            </table>
                        }.into_any(),
                        Err(error) => view! { <ErrorTemplate error/> }.into_any(),
                    })
                }}
            </Suspense>
            <FormError message=Signal::derive(move || error_text(&activate.value().get()))/>
            <FormError message=Signal::derive(move || error_text(&reset.value().get()))/>
            {move || reset.value().get().and_then(Result::ok).map(|m| view! {
                <p class="notice" id="reset-done" role="status">{m}</p>
            })}
            <h2>"New account"</h2>
            <ActionForm action=create node_ref=form attr:id="new-account">
                <input type="hidden" name="csrf" value=viewer.csrf.clone()/>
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
            {move || create.value().get().and_then(Result::ok).map(|m| view! {
                <p class="notice" id="account-created" role="status">{m}</p>
            })}
            <FormError message=Signal::derive(move || error_text(&create.value().get()))/>
        </section>
    }
}

/// Deactivate / reactivate and a new password for one account.
#[component]
fn AccountControls(
    id: i64,
    name: String,
    active: bool,
    me: bool,
    csrf: String,
    activate: ServerAction<SetAccountActive>,
    reset: ServerAction<ResetPassword>,
) -> impl IntoView {
    let (toggle_csrf, toggle_name) = (csrf.clone(), name.clone());
    let toggle = (!me).then(move || {
        let (csrf, name) = (toggle_csrf, toggle_name);
        let label = if active { "Deactivate" } else { "Reactivate" };
        view! {
            <ActionForm action=activate attr:class="inline">
                <input type="hidden" name="csrf" value=csrf.clone()/>
                <input type="hidden" name="user" value=id/>
                <input type="hidden" name="active" value=(!active).to_string()/>
                <button type="submit" class="secondary" aria-label=format!("{label} {name}")>{label}</button>
            </ActionForm>
        }
    });
    view! {
        <span class="status">{if active { "active" } else { "deactivated" }}</span>
        {toggle}
        <details class="reset">
            <summary>"New password"</summary>
            <ActionForm action=reset attr:class="inline">
                <input type="hidden" name="csrf" value=csrf/>
                <input type="hidden" name="user" value=id/>
                <input
                    type="password"
                    name="password"
                    required
                    minlength="8"
                    autocomplete="new-password"
                    aria-label=format!("New password for {name}")
                />
                <button type="submit">"Set"</button>
            </ActionForm>
        </details>
    }
}
