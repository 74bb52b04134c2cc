//! Server side of the item screen: who may see which items of a study, the order of each
//! evaluator's queue, and the mapping from an on-screen position ("Output 2") to the stored
//! output — which is how a label reaches the right system without the browser ever holding
//! an output id or a system name.

use rand::SeedableRng;
use rand::seq::SliceRandom;

use crate::auth::{Role, Viewer};
use crate::error::AppError;

/// How a viewer relates to a study.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    /// A researcher: sees every item, labels nothing (a blind preview).
    Preview,
    /// The primary evaluator: labels every item.
    Primary,
    /// A second evaluator: labels the overlap subset only.
    Second,
}

impl Access {
    /// Whether this viewer labels (and so sees the labels they gave).
    pub fn labels(self) -> bool {
        self != Access::Preview
    }

    /// An evaluator's access from their assignment's role; none is forbidden.
    pub fn of_assignment(role: Option<&str>) -> Result<Access, AppError> {
        match role {
            Some("primary") => Ok(Access::Primary),
            Some("second") => Ok(Access::Second),
            _ => Err(AppError::Forbidden),
        }
    }

    /// 1 when only overlap items are in the queue, for SQL `(? = 0 OR overlap = 1)`.
    pub fn overlap_only(self) -> i64 {
        i64::from(self == Access::Second)
    }
}

/// The viewer's access to `study`: researchers preview, evaluators need an assignment.
pub async fn access(
    pool: &crate::store::Db,
    viewer: &Viewer,
    study: i64,
) -> Result<Access, AppError> {
    let exists = crate::sql!(
        pool,
        one,
        r#"SELECT COUNT(*) AS "count!: i64" FROM studies WHERE id = $1"#,
        study
    )?;
    if exists == 0 {
        return Err(AppError::NotFound);
    }
    if viewer.role == Role::Researcher {
        return Ok(Access::Preview);
    }
    let role = crate::sql!(
        pool,
        optional,
        "SELECT role FROM assignments WHERE study_id = $1 AND user_id = $2",
        study,
        viewer.id
    )?;
    Access::of_assignment(role.as_deref())
}

/// An item as the labeling code needs it.
pub struct QueuedItem {
    pub id: i64,
    /// The study's secret order key (never sent anywhere; see [`shuffled`]).
    pub order_key: Vec<u8>,
}

struct ItemKey {
    id: i64,
    order_key: Option<Vec<u8>>,
}

/// The item at `position` if it is in the viewer's queue (a second evaluator asking for an item
/// outside the overlap gets "not found", like any position that does not exist).
pub async fn queued_item(
    pool: &crate::store::Db,
    study: i64,
    position: i64,
    access: Access,
) -> Result<QueuedItem, AppError> {
    let overlap_only = access.overlap_only();
    let row = crate::sql!(pool, optional as ItemKey, r#"SELECT i.id AS "id!: i64", s.order_key FROM items i JOIN studies s ON s.id = i.study_id
           WHERE i.study_id = $1 AND i.position = $2 AND (CAST($3 AS BIGINT) = 0 OR i.overlap = 1)"#,
        study,
        position,
        overlap_only)?
    .ok_or(AppError::NotFound)?;
    Ok(QueuedItem { id: row.id, order_key: order_key(row.order_key)? })
}

/// The stored output ids of an item in the order `viewer` sees them: a shuffle seeded by the
/// study's secret key, the item and the viewer, so each evaluator has their own order, it never
/// changes, and nobody without the key can compute it.
pub async fn display_order(
    pool: &crate::store::Db,
    item: &QueuedItem,
    viewer: i64,
) -> Result<Vec<i64>, AppError> {
    let ids = crate::sql!(
        pool,
        all,
        r#"SELECT id AS "id!: i64" FROM outputs WHERE item_id = $1 ORDER BY id"#,
        item.id
    )?;
    Ok(shuffled(ids, item, viewer))
}

/// The shortest order key accepted (128 bits); imports write 256.
pub const MIN_ORDER_KEY: usize = 16;

/// A stored order key, refused (as an internal error) when missing or short: an order that an
/// evaluator could compute would unblind the study.
fn order_key(stored: Option<Vec<u8>>) -> Result<Vec<u8>, AppError> {
    match stored {
        Some(key) if key.len() >= MIN_ORDER_KEY => Ok(key),
        _ => Err(AppError::internal("study order key", "missing or shorter than 128 bits")),
    }
}

/// [`display_order`] of output ids already read (in any order): the ids sorted, then shuffled
/// by a ChaCha stream whose 256-bit seed is HMAC-SHA-256(study key, item ‖ viewer). Item ids
/// are sequential and a viewer knows their own id; without the key neither says anything.
pub fn shuffled(mut ids: Vec<i64>, item: &QueuedItem, viewer: i64) -> Vec<i64> {
    use hmac::{Hmac, Mac};
    ids.sort_unstable();
    let mut mac = Hmac::<sha2::Sha256>::new_from_slice(&item.order_key)
        .expect("HMAC takes keys of any length");
    mac.update(b"shopkeeper display order v1");
    mac.update(&item.id.to_le_bytes());
    mac.update(&viewer.to_le_bytes());
    let seed: [u8; 32] = mac.finalize().into_bytes().into();
    ids.shuffle(&mut rand_chacha::ChaCha8Rng::from_seed(seed));
    ids
}

/// Where the viewer is in their queue.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct QueuePlace {
    /// 0-based index of the current item in the queue.
    pub index: i64,
    pub length: i64,
    /// Items of the queue with every output labelled.
    pub done: i64,
    pub previous: Option<i64>,
    pub next: Option<i64>,
}

struct Place {
    index: i64,
    length: i64,
    previous: Option<i64>,
    next: Option<i64>,
}

pub async fn queue_place(
    pool: &crate::store::Db,
    study: i64,
    position: i64,
    access: Access,
    viewer: i64,
) -> Result<QueuePlace, AppError> {
    let overlap_only = access.overlap_only();
    let row = crate::sql!(
        pool,
        one as Place,
        r#"SELECT
             (SELECT COUNT(*) FROM items WHERE study_id = $1 AND (CAST($2 AS BIGINT) = 0 OR overlap = 1)
                AND position < $3) AS "index!: i64",
             (SELECT COUNT(*) FROM items WHERE study_id = $1 AND (CAST($2 AS BIGINT) = 0 OR overlap = 1))
                AS "length!: i64",
             (SELECT MAX(position) FROM items WHERE study_id = $1 AND (CAST($2 AS BIGINT) = 0 OR overlap = 1)
                AND position < $3) AS "previous?: i64",
             (SELECT MIN(position) FROM items WHERE study_id = $1 AND (CAST($2 AS BIGINT) = 0 OR overlap = 1)
                AND position > $3) AS "next?: i64""#,
        study,
        overlap_only,
        position
    )?;
    let done = done_items(pool, study, access, viewer).await?;
    Ok(QueuePlace {
        index: row.index,
        length: row.length,
        done,
        previous: row.previous,
        next: row.next,
    })
}

/// Items of the viewer's queue whose every output carries one of their labels.
pub async fn done_items(
    pool: &crate::store::Db,
    study: i64,
    access: Access,
    viewer: i64,
) -> Result<i64, AppError> {
    let overlap_only = access.overlap_only();
    Ok(crate::sql!(
        pool,
        one,
        {
            sqlite: r#"SELECT COUNT(*) AS "n!: i64" FROM items i
           WHERE i.study_id = $1 AND (CAST($2 AS BIGINT) = 0 OR i.overlap = 1)
             AND (SELECT COUNT(*) FROM outputs o WHERE o.item_id = i.id)
               = (SELECT COUNT(*) FROM outputs o CROSS JOIN labels l ON l.output_id = o.id
                  WHERE o.item_id = i.id AND l.evaluator_id = $3
                    AND (l.label <> 'incorrect' OR l.error_category IS NOT NULL))"#,
            // No output without a complete label: each output probes the labels' unique
            // (output, evaluator) index, whatever the planner knows of the tables (the
            // counting form scanned the evaluator's labels per item before the first ANALYZE).
            postgres: r#"SELECT COUNT(*) AS "n!: i64" FROM items i
           WHERE i.study_id = $1 AND (CAST($2 AS BIGINT) = 0 OR i.overlap = 1)
             AND NOT EXISTS (SELECT 1 FROM outputs o WHERE o.item_id = i.id
                  AND NOT EXISTS (SELECT 1 FROM labels l
                      WHERE l.output_id = o.id AND l.evaluator_id = $3
                        AND (l.label <> 'incorrect' OR l.error_category IS NOT NULL)))"#,
        },
        study,
        overlap_only,
        viewer,
    )?)
}

/// The next item of the viewer's queue after `position` that is not done, wrapping round to
/// the start; `None` when every other item is done.
pub async fn next_open(
    pool: &crate::store::Db,
    study: i64,
    access: Access,
    viewer: i64,
    position: i64,
) -> Result<Option<i64>, AppError> {
    let overlap_only = access.overlap_only();
    let open = crate::sql!(
        pool,
        optional,
        {
            sqlite: r#"SELECT i.position AS "p!: i64" FROM items i
           WHERE i.study_id = $1 AND (CAST($2 AS BIGINT) = 0 OR i.overlap = 1) AND i.position <> $4
             AND (SELECT COUNT(*) FROM outputs o WHERE o.item_id = i.id)
               > (SELECT COUNT(*) FROM outputs o CROSS JOIN labels l ON l.output_id = o.id
                  WHERE o.item_id = i.id AND l.evaluator_id = $3
                    AND (l.label <> 'incorrect' OR l.error_category IS NOT NULL))
           ORDER BY i.position <= $4, i.position LIMIT 1"#,
            // Some output without a complete label (see `done_items`).
            postgres: r#"SELECT i.position AS "p!: i64" FROM items i
           WHERE i.study_id = $1 AND (CAST($2 AS BIGINT) = 0 OR i.overlap = 1) AND i.position <> $4
             AND EXISTS (SELECT 1 FROM outputs o WHERE o.item_id = i.id
                  AND NOT EXISTS (SELECT 1 FROM labels l
                      WHERE l.output_id = o.id AND l.evaluator_id = $3
                        AND (l.label <> 'incorrect' OR l.error_category IS NOT NULL)))
           ORDER BY i.position <= $4, i.position LIMIT 1"#,
        },
        study,
        overlap_only,
        viewer,
        position,
    )?;
    Ok(open)
}

/// The first item of the viewer's queue that still lacks a label (where "continue" resumes),
/// or the first item when all are done; `None` for an empty queue.
pub async fn resume_position(
    pool: &crate::store::Db,
    study: i64,
    access: Access,
    viewer: i64,
) -> Result<Option<i64>, AppError> {
    // Positions start at 0, so "the next open item after -1" is the first open one.
    if let Some(open) = next_open(pool, study, access, viewer, -1).await? {
        return Ok(Some(open));
    }
    let overlap_only = access.overlap_only();
    Ok(crate::sql!(
        pool,
        one,
        r#"SELECT MIN(position) AS "p: i64" FROM items WHERE study_id = $1 AND (CAST($2 AS BIGINT) = 0 OR overlap = 1)"#,
        study,
        overlap_only
    )?)
}

/// What a label change needs, read in one query (the hot path of labeling).
pub struct LabelingTarget {
    pub item: QueuedItem,
    /// The study's error categories.
    pub categories: Vec<String>,
    /// The item's output ids in the order the evaluator sees them ([`display_order`]).
    pub order: Vec<i64>,
}

impl LabelingTarget {
    /// The stored output shown as "Output `display`" (1-based).
    pub fn output_at(&self, display: usize) -> Result<i64, AppError> {
        display.checked_sub(1).and_then(|i| self.order.get(i).copied()).ok_or_else(|| {
            AppError::BadRequest(format!("there is no output {display} on this item"))
        })
    }
}

struct Target {
    user: i64,
    name: String,
    user_role: String,
    csrf_token: String,
    study: Option<i64>,
    order_key: Option<Vec<u8>>,
    error_categories: Option<String>,
    role: Option<String>,
    archived: bool,
    item: Option<i64>,
    overlap: Option<i64>,
    outputs: Option<String>,
}

/// The evaluator signed in with the session whose token hashes to `session`, once `csrf` is
/// that session's, and what their change to the item at `position` of `study` needs: the item
/// if it is in their queue, the study's error categories and the item's outputs in their
/// order. One query — the session, the account, the study, the assignment and the item — since
/// every label submit asks it. Errors: no live session → unauthorized; not an evaluator,
/// or not assigned → forbidden; a wrong CSRF token → bad request; no such study or item, or
/// an item outside a second evaluator's overlap → not found; an archived study → bad request.
pub async fn evaluator_target(
    pool: &crate::store::Db,
    session: &str,
    csrf: &str,
    study: i64,
    position: i64,
) -> Result<(Viewer, LabelingTarget), AppError> {
    let row = crate::sql!(
        pool,
        optional as Target,
        [
            r#"SELECT u.id AS "user!: i64", u.name, u.role AS user_role, se.csrf_token,
                  s.id AS "study?: i64", s.order_key AS "order_key?: Vec<u8>",
                  s.error_categories AS "error_categories?: String", a.role AS "role?: String",
                  s.archived_at IS NOT NULL AS "archived!: bool",
                  i.id AS "item?: i64", i.overlap AS "overlap?: i64","#,
            {
                sqlite: r#"
                  (SELECT group_concat(o.id) FROM outputs o WHERE o.item_id = i.id)"#,
                postgres: r#"
                  (SELECT string_agg(CAST(o.id AS TEXT), ',') FROM outputs o WHERE o.item_id = i.id)"#,
            },
            r#"
                    AS "outputs?: String"
           FROM sessions se
           JOIN users u ON u.id = se.user_id
           LEFT JOIN studies s ON s.id = $2
           LEFT JOIN assignments a ON a.study_id = s.id AND a.user_id = u.id
           LEFT JOIN items i ON i.study_id = s.id AND i.position = $3"#,
            {
                sqlite: r#"
           WHERE se.token_hash = $1 AND se.expires_at > strftime('%Y-%m-%dT%H:%M:%fZ', 'now')"#,
                postgres: r#"
           WHERE se.token_hash = $1 AND se.expires_at > shopkeeper_now()"#,
            },
            r#"
             AND u.deactivated_at IS NULL"#,
        ],
        session,
        study,
        position,
    )?
    .ok_or(AppError::Unauthorized)?;
    let viewer =
        crate::auth::ssr::stored_viewer(row.user, row.name, &row.user_role, row.csrf_token)?;
    if viewer.role != Role::Evaluator {
        return Err(AppError::Forbidden);
    }
    crate::auth::ssr::check_csrf(&viewer, csrf)?;
    let categories = match (row.study, row.error_categories) {
        (Some(_), Some(categories)) => categories,
        _ => return Err(AppError::NotFound),
    };
    let access = Access::of_assignment(row.role.as_deref())?;
    if row.archived {
        return Err(AppError::BadRequest("this study is archived and takes no more labels".into()));
    }
    let id = match (row.item, row.overlap) {
        (Some(id), Some(overlap)) if access != Access::Second || overlap == 1 => id,
        _ => return Err(AppError::NotFound),
    };
    let categories = serde_json::from_str(&categories)
        .map_err(|e| AppError::internal("stored error categories", e))?;
    let ids = row
        .outputs
        .as_deref()
        .unwrap_or_default()
        .split(',')
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<i64>().map_err(|e| AppError::internal("stored output ids", e)))
        .collect::<Result<Vec<_>, _>>()?;
    let item = QueuedItem { id, order_key: order_key(row.order_key)? };
    let order = shuffled(ids, &item, viewer.id);
    Ok((viewer, LabelingTarget { item, categories, order }))
}
