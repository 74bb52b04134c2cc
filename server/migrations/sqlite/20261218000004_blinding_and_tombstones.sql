-- Hardening (issue 19): the secret that orders each evaluator's outputs, and
-- tombstones that keep an undone label's revision.

-- A random per-study key (32 bytes from the OS RNG, written at import) keyed
-- into HMAC-SHA-256 of (item, evaluator) to shuffle the outputs on screen.
-- It never leaves the server: no query that answers a browser or an export
-- selects it. Studies imported before this migration get a key from SQLite's
-- randomblob (seeded from the OS), so their on-screen order changes once.
ALTER TABLE studies ADD COLUMN order_key BLOB;
UPDATE studies SET order_key = randomblob(32) WHERE order_key IS NULL;

-- A cleared label leaves its revision here, so an older save that arrives late
-- (a retry, another tab) is refused instead of bringing the label back.
CREATE TABLE label_tombstones (
    output_id INTEGER NOT NULL REFERENCES outputs (id) ON DELETE CASCADE,
    evaluator_id INTEGER NOT NULL REFERENCES users (id) ON DELETE CASCADE,
    revision INTEGER NOT NULL CHECK (revision > 0),
    PRIMARY KEY (output_id, evaluator_id)
);
