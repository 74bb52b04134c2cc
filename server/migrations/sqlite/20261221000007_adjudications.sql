-- Adjudication (issue 21): a researcher's decision on a unit (item, system) the
-- evaluators disagreed on. One per output; the results read it as the evaluator
-- "adjudicated" (over the primary evaluator's labels elsewhere), never as a rater.
CREATE TABLE adjudications (
    output_id INTEGER PRIMARY KEY REFERENCES outputs (id) ON DELETE CASCADE,
    researcher_id INTEGER NOT NULL REFERENCES users (id) ON DELETE CASCADE,
    label TEXT NOT NULL CHECK (label IN ('correct', 'incorrect', 'cannot_judge')),
    -- An incorrect decision names its error category, as a complete label does.
    error_category TEXT CHECK ((label = 'incorrect') = (error_category IS NOT NULL)),
    comment TEXT NOT NULL DEFAULT '',
    created_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    updated_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

-- The name is reserved from now on; an account that already had it keeps its
-- labels under a name of its own.
UPDATE users SET name = name || ' (account)' WHERE lower(name) = 'adjudicated';
