-- Labeling: which items second evaluators also label (the overlap subset),
-- and a per-label revision so a retried or reordered submit never overwrites
-- a newer answer.

-- 1 when the item is in the study's seeded, stratified overlap sample.
ALTER TABLE items ADD COLUMN overlap INTEGER NOT NULL DEFAULT 0 CHECK (overlap IN (0, 1));

-- Incremented by the browser on every change of one label; the server keeps
-- the highest revision it has seen.
ALTER TABLE labels ADD COLUMN revision INTEGER NOT NULL DEFAULT 0 CHECK (revision >= 0);

-- Time spent on an item by an evaluator, kept even before the first label.
CREATE TABLE item_visits (
    item_id INTEGER NOT NULL REFERENCES items (id) ON DELETE CASCADE,
    evaluator_id INTEGER NOT NULL REFERENCES users (id) ON DELETE CASCADE,
    duration_ms INTEGER NOT NULL DEFAULT 0 CHECK (duration_ms >= 0),
    updated_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    PRIMARY KEY (item_id, evaluator_id)
);

CREATE INDEX items_overlap ON items (study_id, overlap, position);
CREATE INDEX sessions_user ON sessions (user_id);
