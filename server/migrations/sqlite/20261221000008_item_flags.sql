-- Flags (issue 20, 9): an evaluator marks an item for the researcher with a note
-- (a broken transcript, a database that looks wrong), apart from any label and
-- from "cannot judge". One per evaluator and item; removing the flag deletes it.
CREATE TABLE item_flags (
    item_id INTEGER NOT NULL REFERENCES items (id) ON DELETE CASCADE,
    evaluator_id INTEGER NOT NULL REFERENCES users (id) ON DELETE CASCADE,
    note TEXT NOT NULL DEFAULT '',
    updated_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    PRIMARY KEY (item_id, evaluator_id)
);
