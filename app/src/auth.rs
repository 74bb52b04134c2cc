//! Who is asking: accounts, sign-in sessions and roles.
//!
//! A session is a random token in an `HttpOnly`, `SameSite=Strict` cookie; the database keeps
//! only its SHA-256. Passwords are hashed with Argon2id. Every mutating server function takes
//! the session's CSRF token as an argument and checks it ([`ssr::check_csrf`]); the router also
//! refuses cross-origin posts. Pages and server functions ask [`ssr::require`] for the role
//! they need, so a missing check is visible in the code of the function itself.

use leptos::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::AppError;

/// What an account may do: researchers manage studies and read results; evaluators label.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    Researcher,
    Evaluator,
}

impl Role {
    pub fn code(self) -> &'static str {
        match self {
            Role::Researcher => "researcher",
            Role::Evaluator => "evaluator",
        }
    }

    pub fn from_code(code: &str) -> Option<Role> {
        match code {
            "researcher" => Some(Role::Researcher),
            "evaluator" => Some(Role::Evaluator),
            _ => None,
        }
    }
}

/// The signed-in account as pages see it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Viewer {
    pub id: i64,
    pub name: String,
    pub role: Role,
    /// The session's CSRF token, sent back with every change.
    pub csrf: String,
}

/// The signed-in account, if any.
#[server(endpoint = "me")]
pub async fn current_viewer() -> Result<Option<Viewer>, AppError> {
    ssr::viewer().await
}

/// Whether the workbench still needs its first researcher account.
#[server(endpoint = "needs_setup")]
pub async fn needs_setup() -> Result<bool, AppError> {
    let state = expect_context::<crate::state::AppState>();
    Ok(crate::sql!(&state.pool, one, r#"SELECT COUNT(*) AS "count!: i64" FROM users"#)? == 0)
}

/// Signs in and sends the browser to `next` (a local path) or the home page.
#[server(endpoint = "login")]
pub async fn login(name: String, password: String, next: Option<String>) -> Result<(), AppError> {
    let state = expect_context::<crate::state::AppState>();
    // Decided before anything is written: `next` can never fail the request after the session
    // row exists.
    let next = ssr::local_path(next.as_deref());
    state.throttle.attempt(&name, ssr::client_address()).map_err(AppError::TooManyRequests)?;
    let user = ssr::authenticate(&state.pool, name.trim(), &password).await?;
    ssr::start_session(&state, user).await?;
    leptos_axum::redirect(&next);
    Ok(())
}

/// Ends the current session.
#[server(endpoint = "logout")]
pub async fn logout(csrf: String) -> Result<(), AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = ssr::require(None).await?;
    ssr::check_csrf(&viewer, &csrf)?;
    ssr::end_session(&state).await?;
    leptos_axum::redirect("/login");
    Ok(())
}

/// Creates the first researcher account; refused once any account exists.
#[server(endpoint = "setup")]
pub async fn setup(name: String, password: String, confirm: String) -> Result<(), AppError> {
    let state = expect_context::<crate::state::AppState>();
    if password != confirm {
        return Err(AppError::BadRequest("the two passwords differ".into()));
    }
    let mut tx = state.pool.begin().await?;
    if crate::sql!(&mut tx, one, r#"SELECT COUNT(*) AS "count!: i64" FROM users"#)? > 0 {
        return Err(AppError::Forbidden);
    }
    let id = ssr::insert_user(&mut tx, &name, Role::Researcher, &password).await?;
    tx.commit().await?;
    ssr::start_session(&state, id).await?;
    leptos_axum::redirect("/");
    Ok(())
}

#[cfg(feature = "ssr")]
pub mod ssr {
    use super::{Role, Viewer};
    use crate::error::AppError;
    use crate::state::AppState;
    use argon2::Argon2;
    use argon2::password_hash::{PasswordHash, PasswordHasher, PasswordVerifier, SaltString};
    use http::header::{COOKIE, HeaderValue, SET_COOKIE};
    use leptos::prelude::*;
    use rand::RngCore;
    use sha2::{Digest, Sha256};

    /// Name of the session cookie.
    pub const SESSION_COOKIE: &str = "shopkeeper_session";
    /// How long a sign-in lasts.
    pub const SESSION_DAYS: i64 = 14;
    /// Shortest password accepted for a new account.
    pub const MIN_PASSWORD: usize = 8;

    /// A random 256-bit token, hex encoded.
    pub fn random_token() -> String {
        let mut bytes = [0_u8; 32];
        rand::rng().fill_bytes(&mut bytes);
        bytes.iter().map(|b| format!("{b:02x}")).collect()
    }

    fn token_hash(token: &str) -> String {
        Sha256::digest(token.as_bytes()).iter().map(|b| format!("{b:02x}")).collect()
    }

    pub fn hash_password(password: &str) -> Result<String, AppError> {
        let mut bytes = [0_u8; 16];
        rand::rng().fill_bytes(&mut bytes);
        let salt = SaltString::encode_b64(&bytes).map_err(|e| AppError::internal("salt", e))?;
        Argon2::default()
            .hash_password(password.as_bytes(), &salt)
            .map(|hash| hash.to_string())
            .map_err(|e| AppError::internal("password hashing", e))
    }

    /// An Argon2id hash of a password nobody has, made once: unknown names are verified
    /// against it, so a sign-in takes as long whether the name exists or not (no user
    /// enumeration by timing).
    fn dummy_hash() -> &'static str {
        static DUMMY: std::sync::LazyLock<String> =
            std::sync::LazyLock::new(|| hash_password(&random_token()).unwrap_or_default());
        &DUMMY
    }

    /// The address of the client being answered, when the server knows it (`ConnectInfo`).
    pub fn client_address() -> Option<std::net::IpAddr> {
        let parts = use_context::<http::request::Parts>()?;
        parts
            .extensions
            .get::<axum::extract::ConnectInfo<std::net::SocketAddr>>()
            .map(|info| info.0.ip())
    }

    fn verify_password(password: &str, stored: &str) -> bool {
        PasswordHash::new(stored)
            .is_ok_and(|hash| Argon2::default().verify_password(password.as_bytes(), &hash).is_ok())
    }

    /// Checks a new account's name and password, the one place these rules live.
    pub fn validate_account(name: &str, password: &str) -> Result<(), AppError> {
        let name = name.trim();
        if name.is_empty() || name.chars().count() > 64 {
            return Err(AppError::BadRequest("a name needs 1 to 64 characters".into()));
        }
        if name.chars().any(|c| c.is_control() || c == ',') {
            return Err(AppError::BadRequest(format!(
                "name {name:?} may not contain commas or control characters"
            )));
        }
        if name.eq_ignore_ascii_case(learn::stats::ADJUDICATED) {
            return Err(AppError::BadRequest(format!(
                "the name {name:?} is reserved for a study's adjudicated labels"
            )));
        }
        validate_password(password)
    }

    /// Checks a new password (at account creation and at a reset).
    pub fn validate_password(password: &str) -> Result<(), AppError> {
        if password.chars().count() < MIN_PASSWORD {
            return Err(AppError::BadRequest(format!(
                "a password needs at least {MIN_PASSWORD} characters"
            )));
        }
        Ok(())
    }

    /// Deactivates an account (its sessions are deleted in the same transaction; its labels
    /// and assignments stay) or reactivates it. `NotFound` for an unknown id.
    pub async fn set_active(
        pool: &crate::store::Db,
        user: i64,
        active: bool,
    ) -> Result<(), AppError> {
        let mut tx = pool.begin().await?;
        let changed = crate::sql!(
            &mut tx,
            execute,
            [
                r#"UPDATE users SET deactivated_at = CASE WHEN $1 THEN NULL"#,
                {
                    sqlite: r#"
                 ELSE COALESCE(deactivated_at, strftime('%Y-%m-%dT%H:%M:%fZ', 'now')) END"#,
                    postgres: r#"
                 ELSE COALESCE(deactivated_at, shopkeeper_now()) END"#,
                },
                r#"
             WHERE id = $2"#,
            ],
            active,
            user,
        )?;
        if changed == 0 {
            return Err(AppError::NotFound);
        }
        if !active {
            crate::sql!(&mut tx, execute, "DELETE FROM sessions WHERE user_id = $1", user)?;
        }
        tx.commit().await?;
        Ok(())
    }

    /// Sets a new password and ends the account's sessions but the one whose CSRF token is
    /// `keep` (a researcher resetting their own); answers the account's name.
    pub async fn set_password(
        pool: &crate::store::Db,
        user: i64,
        password: &str,
        keep: Option<&str>,
    ) -> Result<String, AppError> {
        validate_password(password)?;
        let hash = hash_password(password)?;
        let mut tx = pool.begin().await?;
        let name = crate::sql!(
            &mut tx,
            optional,
            "UPDATE users SET password_hash = $1 WHERE id = $2 RETURNING name",
            hash,
            user
        )?
        .ok_or(AppError::NotFound)?;
        let keep = keep.unwrap_or_default();
        crate::sql!(
            &mut tx,
            execute,
            "DELETE FROM sessions WHERE user_id = $1 AND csrf_token <> $2",
            user,
            keep
        )?;
        tx.commit().await?;
        Ok(name)
    }

    /// Inserts an account; a taken name is a one-line bad request.
    pub async fn insert_user(
        conn: &mut crate::store::Tx,
        name: &str,
        role: Role,
        password: &str,
    ) -> Result<i64, AppError> {
        validate_account(name, password)?;
        let name = name.trim();
        let hash = hash_password(password)?;
        let role = role.code();
        let inserted = crate::sql!(
            &mut *conn,
            optional,
            r#"INSERT INTO users (name, role, password_hash) VALUES ($1, $2, $3)
               ON CONFLICT (name) DO NOTHING RETURNING id AS "id!: i64""#,
            name,
            role,
            hash
        )?;
        inserted.ok_or_else(|| AppError::BadRequest(format!("the name {name:?} is taken")))
    }

    /// The account `name` if `password` is its password.
    pub async fn authenticate(
        pool: &crate::store::Db,
        name: &str,
        password: &str,
    ) -> Result<i64, AppError> {
        let user = crate::sql!(
            pool,
            optional,
            r#"SELECT id AS "id!: i64", password_hash,
                      deactivated_at IS NOT NULL AS "deactivated!: bool"
               FROM users WHERE name = $1"#,
            name
            => |u| (u.id, u.password_hash, u.deactivated)
        )?;
        // Argon2 runs whatever the name: against the account's hash, or the dummy one.
        let hash = user.as_ref().and_then(|(_, hash, _)| hash.as_deref());
        let verified = verify_password(password, hash.unwrap_or(dummy_hash()));
        match user {
            // Said only to someone who knows the password: nothing to learn for anyone else.
            Some((_, Some(_), true)) if verified => Err(AppError::BadRequest(
                "this account is deactivated; a researcher can reactivate it".into(),
            )),
            Some((id, Some(_), _)) if verified => Ok(id),
            _ => Err(AppError::BadRequest("unknown name or wrong password".into())),
        }
    }

    fn set_cookie(value: String) {
        if let (Some(response), Ok(value)) =
            (use_context::<leptos_axum::ResponseOptions>(), HeaderValue::from_str(&value))
        {
            response.append_header(SET_COOKIE, value);
        }
    }

    /// Opens a session for `user` and sets its cookie on the response.
    pub async fn start_session(state: &AppState, user: i64) -> Result<(), AppError> {
        let token = random_token();
        let hash = token_hash(&token);
        let csrf = random_token();
        let days = format!("+{SESSION_DAYS} days");
        crate::sql!(
            &state.pool,
            execute,
            [
                r#"INSERT INTO sessions (token_hash, user_id, csrf_token, expires_at)"#,
                {
                    sqlite: r#"
             VALUES ($1, $2, $3, strftime('%Y-%m-%dT%H:%M:%fZ', 'now', $4))"#,
                    postgres: r#"
             VALUES ($1, $2, $3, shopkeeper_later($4))"#,
                },
            ],
            hash,
            user,
            csrf,
            days,
        )?;
        crate::sql!(
            &state.pool,
            execute,
            {
                sqlite: "DELETE FROM sessions WHERE expires_at < strftime('%Y-%m-%dT%H:%M:%fZ', 'now')",
                postgres: "DELETE FROM sessions WHERE expires_at < shopkeeper_now()",
            },
        )?;
        let secure = if state.secure_cookies { "; Secure" } else { "" };
        set_cookie(format!(
            "{SESSION_COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict; Max-Age={}{secure}",
            SESSION_DAYS * 24 * 3600
        ));
        Ok(())
    }

    /// Deletes the current session and clears its cookie.
    pub async fn end_session(state: &AppState) -> Result<(), AppError> {
        if let Some(token) = session_token() {
            let hash = token_hash(&token);
            crate::sql!(&state.pool, execute, "DELETE FROM sessions WHERE token_hash = $1", hash)?;
        }
        set_cookie(format!("{SESSION_COOKIE}=; Path=/; HttpOnly; SameSite=Strict; Max-Age=0"));
        Ok(())
    }

    /// The session token of the request being answered.
    fn session_token() -> Option<String> {
        let parts = use_context::<http::request::Parts>()?;
        session_token_in(&parts.headers)
    }

    /// The stored hash of the request's session token, for queries that look the session up
    /// together with what the request asks for.
    pub fn session_hash() -> Option<String> {
        session_token().map(|token| token_hash(&token))
    }

    /// The session token in a request's `Cookie` headers.
    pub fn session_token_in(headers: &http::HeaderMap) -> Option<String> {
        headers
            .get_all(COOKIE)
            .iter()
            .filter_map(|v| v.to_str().ok())
            .flat_map(cookie::Cookie::split_parse)
            .filter_map(Result::ok)
            .find(|c| c.name() == SESSION_COOKIE)
            .map(|c| c.value().to_owned())
            .filter(|v| !v.is_empty())
    }

    /// The account of a session token, if the session is live.
    pub async fn viewer_of(
        pool: &crate::store::Db,
        token: &str,
    ) -> Result<Option<Viewer>, AppError> {
        let hash = token_hash(token);
        let row = crate::sql!(
            pool,
            optional,
            [
                r#"SELECT u.id AS "id!: i64", u.name, u.role, s.csrf_token
               FROM sessions s JOIN users u ON u.id = s.user_id"#,
                {
                    sqlite: r#"
               WHERE s.token_hash = $1 AND s.expires_at > strftime('%Y-%m-%dT%H:%M:%fZ', 'now')"#,
                    postgres: r#"
               WHERE s.token_hash = $1 AND s.expires_at > shopkeeper_now()"#,
                },
                r#"
                 AND u.deactivated_at IS NULL"#,
            ],
            hash
            => |r| (r.id, r.name, r.role, r.csrf_token)
        )?;
        row.map(|(id, name, role, csrf)| stored_viewer(id, name, &role, csrf)).transpose()
    }

    /// A viewer from its stored fields (the role by its code).
    pub fn stored_viewer(
        id: i64,
        name: String,
        role: &str,
        csrf: String,
    ) -> Result<Viewer, AppError> {
        let role = Role::from_code(role).ok_or_else(|| AppError::internal("role", role))?;
        Ok(Viewer { id, name, role, csrf })
    }

    /// The signed-in account of the request being answered.
    pub async fn viewer() -> Result<Option<Viewer>, AppError> {
        let state = expect_context::<AppState>();
        match session_token() {
            Some(token) => viewer_of(&state.pool, &token).await,
            None => Ok(None),
        }
    }

    /// The signed-in account, which must have `role` when one is given.
    pub async fn require(role: Option<Role>) -> Result<Viewer, AppError> {
        let viewer = viewer().await?.ok_or(AppError::Unauthorized)?;
        match role {
            Some(role) if viewer.role != role => Err(AppError::Forbidden),
            _ => Ok(viewer),
        }
    }

    /// Refuses a change whose CSRF token is not the session's.
    pub fn check_csrf(viewer: &Viewer, token: &str) -> Result<(), AppError> {
        let (a, b) = (viewer.csrf.as_bytes(), token.as_bytes());
        let same =
            a.len() == b.len() && a.iter().zip(b).fold(0_u8, |acc, (x, y)| acc | (x ^ y)) == 0;
        if same {
            Ok(())
        } else {
            Err(AppError::BadRequest("the form has expired; reload the page".into()))
        }
    }

    /// The longest `next` path kept.
    pub const MAX_NEXT: usize = 2048;

    /// `next` if it is a same-site path, else `/` (no open redirects, nothing a header cannot
    /// carry): it starts with one `/`, holds no `\\`, no `//` and no control character
    /// (browsers drop tabs and newlines from URLs, so `/\t/evil.example` is `//evil.example`,
    /// another host), is printable ASCII and at most [`MAX_NEXT`] bytes long.
    pub fn local_path(next: Option<&str>) -> String {
        match next {
            Some(path)
                if path.starts_with('/')
                    && path.len() <= MAX_NEXT
                    && !path.contains("//")
                    && !path.contains('\\')
                    && path.bytes().all(|b| b.is_ascii_graphic()) =>
            {
                path.to_owned()
            }
            _ => "/".to_owned(),
        }
    }
}
